"""Accelerometer weak models (thesis §3.6.2): bias from free fall, then S and b from stable positions.

1. Free fall (protocol #2): the true specific force is 0, so the mean raw reading in the window is b_a.
2. Norm fit (filled in): with b_a known, the readings at P ≥ 6 rests satisfy (y − b)ᵀ P (y − b) = g², linear
   in the 6 entries of P = S⁻ᵀ S⁻¹; S is its upper-triangular factor (the gauge, :mod:`.gauge`). The thesis
   keeps the datasheet's diagonal S here; the norm fit gives the turn axes that the gyro model needs.
3. Refinement between stable positions (3.7): x_{n+1} = R_{n+1←n} x_n for calibrated means x = S⁻¹(y − b) of
   consecutive rests, R from the calibrated gyro, together with the free-fall equations S⁻¹(y_ff − b) = 0.
   With M = S⁻¹ and c = S⁻¹ b both are linear and homogeneous in (M, c); the smallest right singular vector
   solves them and the mean norm at the rests = g fixes the scale. All 12 parameters are free, so the
   accelerometer is aligned with its gyro (the thesis's argument for 3.7).
"""

from __future__ import annotations

import numpy as np

from imocap.core.calibration.gauge import upper_from_norm_form
from imocap.core.calibration.triad import TriadCalibration


def free_fall_bias(acc_raw: np.ndarray) -> np.ndarray:
    """b_a [..., 3] m/s²: the mean raw reading over a free-fall window. acc_raw: [L, ..., 3]."""
    return np.mean(acc_raw, axis=0)


def norm_fit_given_bias(rest_means: np.ndarray, bias: np.ndarray, gravity: float) -> TriadCalibration:
    """S (upper triangular) with |S⁻¹(y_n − b)| = g at every rest, b given. rest_means: [P ≥ 6, 3] m/s²."""
    x = np.asarray(rest_means, dtype=float) - bias
    if x.shape[0] < 6:
        raise ValueError(f"accelerometer norm fit: needs at least 6 stable positions, got {x.shape[0]}")
    rows = np.stack(
        [x[:, 0] ** 2, x[:, 1] ** 2, x[:, 2] ** 2, 2 * x[:, 0] * x[:, 1], 2 * x[:, 0] * x[:, 2], 2 * x[:, 1] * x[:, 2]],
        axis=1,
    )
    p, *_ = np.linalg.lstsq(rows, np.full(x.shape[0], gravity**2), rcond=None)
    P = np.array([[p[0], p[3], p[4]], [p[3], p[1], p[5]], [p[4], p[5], p[2]]])
    try:
        return TriadCalibration(S=upper_from_norm_form(P), b=bias)
    except np.linalg.LinAlgError as e:
        raise ValueError("accelerometer norm fit: the stable positions do not cover enough directions") from e


def rotation_pair_rows(y_from: np.ndarray, y_to: np.ndarray, R_to_from: np.ndarray) -> np.ndarray:
    """Rows [3K, 12] of M y_to − c − R (M y_from − c) = 0 in θ = [M row-major (9), c (3)].

    y_from, y_to: [K, 3] raw readings; R_to_from: [K, 3, 3], x_to = R x_from for the true (calibrated) signal.
    """
    K = y_from.shape[0]
    eye = np.eye(3)
    # d/dM_kj of row i: δ_ik y_to_j − R_ik y_from_j ; d/dc_k: −δ_ik + R_ik
    dM = eye[None, :, :, None] * y_to[:, None, None, :] - R_to_from[:, :, :, None] * y_from[:, None, None, :]
    dc = -eye[None] + R_to_from
    return np.concatenate([dM.reshape(K, 3, 9), dc], axis=2).reshape(3 * K, 12)


def zero_rows(y_zero: np.ndarray) -> np.ndarray:
    """Rows [3F, 12] of M y − c = 0 (free fall: the true signal is 0). y_zero: [F, 3] raw."""
    F = y_zero.shape[0]
    dM = np.eye(3)[None, :, :, None] * y_zero[:, None, None, :]
    dc = np.broadcast_to(-np.eye(3), (F, 3, 3))
    return np.concatenate([dM.reshape(F, 3, 9), dc], axis=2).reshape(3 * F, 12)


def solve_homogeneous(rows: np.ndarray, y_norm: np.ndarray, norm: float) -> TriadCalibration:
    """The (M, c) of the smallest right singular vector of rows [R, 12], scaled so that mean |M y − c| over
    y_norm [P, 3] is ``norm`` and det M > 0. Returns the TriadCalibration S = M⁻¹, b = M⁻¹ c."""
    scale = np.linalg.norm(rows, axis=0)
    scale[scale == 0] = 1.0
    _, _, vt = np.linalg.svd(rows / scale, full_matrices=False)
    theta = vt[-1] / scale
    M, c = theta[:9].reshape(3, 3), theta[9:]
    if np.linalg.det(M) < 0:
        M, c = -M, -c
    k = norm / np.mean(np.linalg.norm(y_norm @ M.T - c, axis=-1))
    M, c = k * M, k * c
    S = np.linalg.inv(M)
    return TriadCalibration(S=S, b=S @ c)


def refine_between_positions(
    rest_from: np.ndarray,
    rest_to: np.ndarray,
    R_to_from: np.ndarray,
    free_fall: np.ndarray,
    rest_means: np.ndarray,
    gravity: float,
    free_fall_weight: float = 10.0,
) -> TriadCalibration:
    """Accelerometer S, b by (3.7) plus the free-fall equations (see the module docstring).

    rest_from, rest_to: [K, 3] raw means of consecutive rests; R_to_from: [K, 3, 3] from the calibrated gyro;
    free_fall: [F, 3] raw free-fall means; rest_means: [P, 3] raw means of all rests (the norm g, m/s²).
    """
    rows = np.concatenate([rotation_pair_rows(rest_from, rest_to, R_to_from), free_fall_weight * zero_rows(free_fall)])
    return solve_homogeneous(rows, rest_means, gravity)
