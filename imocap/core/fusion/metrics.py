"""Orientation error metrics of the BROAD benchmark (Laidig et al. 2021), in the earth frame.

``q_err = q_est ⊗ q_gt⁻¹`` with components [w, x, y, z]: total error 2·acos|w|, heading error
(about the vertical) 2·atan|z / w|, inclination error (remaining tilt) 2·acos√(w² + z²).
RMSE over selected samples, NaN ground truth skipped, in degrees.
"""

from __future__ import annotations

import numpy as np

from imocap.core import rotations as rot


def error_angles(q_est: np.ndarray, q_gt: np.ndarray) -> dict[str, np.ndarray]:
    """Per-sample total, heading and inclination errors (rad) of q_est against q_gt, both [..., 4] ENU.

    NaN ground truth gives NaN errors.
    """
    qe = rot.normalize(np.asarray(q_est, dtype=float))
    qg = np.asarray(q_gt, dtype=float)
    qg = qg / np.linalg.norm(qg, axis=-1, keepdims=True)
    e = rot.mul(qe, rot.conj(qg))
    w, z = e[..., 0], e[..., 3]
    with np.errstate(invalid="ignore", divide="ignore"):
        total = 2.0 * np.arccos(np.clip(np.abs(w), 0.0, 1.0))
        heading = 2.0 * np.arctan(np.abs(z / w))
        inclination = 2.0 * np.arccos(np.clip(np.sqrt(w * w + z * z), 0.0, 1.0))
    return {"total": total, "heading": heading, "inclination": inclination}


def rmse_deg(q_est: np.ndarray, q_gt: np.ndarray, mask: np.ndarray | None = None) -> dict[str, float]:
    """RMSE in degrees of the three error angles over samples where mask is true (all if None).

    q_est, q_gt: [T, 4]; mask: [T] bool. NaN ground truth drops out (nanmean).
    """
    errs = error_angles(q_est, q_gt)
    out = {}
    for k, e in errs.items():
        sel = e if mask is None else e[np.asarray(mask, dtype=bool)]
        out[k] = float(np.degrees(np.sqrt(np.nanmean(sel**2)))) if np.any(np.isfinite(sel)) else float("nan")
    return out
