"""The frame a self-calibration can fix (the gauge): the accelerometer's S is upper triangular.

Without an external orientation reference, a sensor's three triads can be calibrated only up to one common
rotation Q of its frame: readings y = S x + b are explained equally by S Qᵀ and the rotated signals Q x.
The thesis leaves this open; here the frame is fixed as in multi-position calibration: Q makes the
accelerometer's S upper triangular with a positive diagonal (its x axis is the frame's x, its y axis lies in
the frame's x–y plane). Every estimate in this package is in that frame; the truth is compared after the
same rotation (:func:`to_acc_gauge`), which is the RQ decomposition S_acc = U Q.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import rq

from imocap.core.calibration.triad import SensorCalibration, TriadCalibration


def acc_gauge_rotation(S_acc: np.ndarray) -> np.ndarray:
    """Q [3, 3] (rotation) with S_acc Qᵀ upper triangular, positive diagonal. S_acc: [3, 3]."""
    U, Q = rq(np.asarray(S_acc, dtype=float))
    flip = np.diag(np.sign(np.diag(U)))
    Q = flip @ Q  # U flip · flip Q = S; U flip has a positive diagonal
    if np.linalg.det(Q) < 0:
        raise ValueError("gauge: the accelerometer's S has a negative determinant (a mirrored triad)")
    return Q


def upper_from_norm_form(P: np.ndarray) -> np.ndarray:
    """S [3, 3] upper triangular (positive diagonal) with (S⁻¹)ᵀ S⁻¹ = P. P: [3, 3] symmetric positive definite."""
    L = np.linalg.cholesky(P)  # P = L Lᵀ, and M = Lᵀ (upper) has MᵀM = P
    return np.linalg.inv(L.T)


def rotate_frame(cal: SensorCalibration, Q: np.ndarray) -> SensorCalibration:
    """The calibration of the same sensor in a frame rotated by Q [3, 3]: S → S Qᵀ for every triad."""
    return SensorCalibration(
        **{t: TriadCalibration(S=getattr(cal, t).S @ Q.T, b=getattr(cal, t).b) for t in ("acc", "gyr", "mag")}
    )


def to_acc_gauge(cal: SensorCalibration) -> SensorCalibration:
    """A sensor's calibration in the gauge of this package (the accelerometer's S upper triangular)."""
    return rotate_frame(cal, acc_gauge_rotation(cal.acc.S))
