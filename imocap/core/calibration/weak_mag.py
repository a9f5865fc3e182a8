"""Magnetometer weak models (thesis §3.6.2): hard iron from extremes (3.9), full model from rotations (3.10).

(3.9) b_m = (max + min)/2 per axis over the dynamic data (after outlier rejection: the ``reject`` fraction
of samples at each end is dropped), with the datasheet's S = I: a weak model.

(3.10) The field is constant over a rotation, so calibrated readings obey x_t = R_{t←ref} x_ref with R from
the calibrated gyro. Fix of the thesis: it pairs consecutive samples (t−1, t), whose change at 100 Hz is
about the magnetometer's noise; here each dynamic sample is paired with the mean of the rest before its
segment (ref), which keeps the equations well above the noise. Linear and homogeneous in (M = S⁻¹, c = S⁻¹b)
as the accelerometer's (3.7) (:func:`.weak_acc.solve_homogeneous`); the scale is the local field intensity
(µT), which no rotation reveals: given, or the raw norm after (3.9).
"""

from __future__ import annotations

import numpy as np

from imocap.core.calibration.triad import TriadCalibration
from imocap.core.calibration.weak_acc import rotation_pair_rows, solve_homogeneous


def hard_iron_minmax(mag_raw: np.ndarray, reject: float = 0.005) -> np.ndarray:
    """b_m [3] µT by (3.9). mag_raw: [L, 3] raw µT (NaN rows skipped)."""
    m = mag_raw[np.all(np.isfinite(mag_raw), axis=-1)]
    lo, hi = np.quantile(m, [reject, 1.0 - reject], axis=0) if reject > 0 else (m.min(axis=0), m.max(axis=0))
    return 0.5 * (lo + hi)


def field_norm_after_hard_iron(mag_raw: np.ndarray, hard_iron: np.ndarray) -> float:
    """µT: the mean raw norm after removing the hard iron (the scale when the field intensity is unknown)."""
    m = mag_raw[np.all(np.isfinite(mag_raw), axis=-1)]
    return float(np.mean(np.linalg.norm(m - hard_iron, axis=-1)))


def fit_rotation_model(
    y_ref: np.ndarray, y: np.ndarray, R_t_from_ref: np.ndarray, field_ut: float, y_norm: np.ndarray
) -> TriadCalibration:
    """Magnetometer S, b by (3.10) (see the module docstring).

    y_ref: [K, 3] raw reference readings (rest means); y: [K, 3] raw readings paired with them; R_t_from_ref:
    [K, 3, 3] rotations from the calibrated gyro (x_t = R x_ref); field_ut: the field intensity (µT); y_norm:
    [P, 3] raw readings whose mean calibrated norm is field_ut.
    """
    ok = np.all(np.isfinite(y), axis=-1) & np.all(np.isfinite(y_ref), axis=-1)
    return solve_homogeneous(rotation_pair_rows(y_ref[ok], y[ok], R_t_from_ref[ok]), y_norm, field_ut)
