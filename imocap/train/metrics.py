"""Pose-model metrics (numpy): MPJAE per thesis group (Table 7.1) and σ calibration.

MPJAE: mean angle (deg) between predicted and true rotation of each joint (exp-maps → quaternions),
over valid frames. Groups of the 15 predicted joints: distal = shoulders and hips, tracking = knees,
elbows and head, other = the rest (spine1–3, neck, collars). σ coverage: fraction of exp-map
components with |y − μ| ≤ σ (68.3 % for a calibrated Gaussian); Spearman: rank correlation of σ and
|y − μ| over all components.
"""

from __future__ import annotations

import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_NAMES, MAJOR_JOINTS

GROUPS: dict[str, tuple[str, ...]] = {
    "distal": ("left_shoulder", "right_shoulder", "left_hip", "right_hip"),
    "tracking": ("left_knee", "right_knee", "left_elbow", "right_elbow", "head"),
}
_MAJOR_NAMES = [JOINT_NAMES[j] for j in MAJOR_JOINTS]
GROUPS["other"] = tuple(n for n in _MAJOR_NAMES if not any(n in g for g in GROUPS.values()))
GROUP_INDEX = {g: [_MAJOR_NAMES.index(n) for n in names] for g, names in GROUPS.items()}


def joint_angle_deg(mu: np.ndarray, y: np.ndarray) -> np.ndarray:
    """[..., 15] deg, angle between the rotations of exp-maps mu and y [..., 45]."""
    a = rot.from_rotvec(np.asarray(mu, float).reshape(*mu.shape[:-1], -1, 3))
    b = rot.from_rotvec(np.asarray(y, float).reshape(*y.shape[:-1], -1, 3))
    return np.degrees(rot.angle_between(a, b))


def pose_metrics(mu: np.ndarray, logsig: np.ndarray, y: np.ndarray, weight: np.ndarray | None = None) -> dict:
    """Metrics over frames (any leading shape) of mu, logsig, y [..., 45]; weight [...] (0: padding)."""
    mu, logsig, y = (np.asarray(a, float).reshape(-1, a.shape[-1]) for a in (mu, logsig, y))
    if weight is not None:
        keep = np.asarray(weight).reshape(-1) > 0
        mu, logsig, y = mu[keep], logsig[keep], y[keep]
    ang = joint_angle_deg(mu, y)  # [N, 15]
    err = np.abs(y - mu)
    sig = np.exp(logsig)
    from scipy.stats import spearmanr

    sub = slice(None, None, max(1, err.size // 2_000_000))  # subsample big sets for the rank correlation
    rho = spearmanr(sig.reshape(-1)[sub], err.reshape(-1)[sub]).statistic
    return {
        "frames": int(len(mu)),
        "mpjae_deg": {g: float(ang[:, idx].mean()) for g, idx in GROUP_INDEX.items()} | {"all15": float(ang.mean())},
        "mpjae_deg_per_joint": {n: float(ang[:, i].mean()) for i, n in enumerate(_MAJOR_NAMES)},
        "rmse_rad": float(np.sqrt(np.mean((y - mu) ** 2))),
        "sigma": {
            "within_1sigma": float(np.mean(err <= sig)),
            "within_2sigma": float(np.mean(err <= 2 * sig)),
            "spearman": float(rho),
            "mean_sigma_rad": float(sig.mean()),
        },
    }
