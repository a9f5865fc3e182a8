"""Pose-accuracy metrics against ground truth (thesis §7.6, Table 7.1; TransPose/PIP evaluation).

All functions take SMPL parent-relative exp-maps ``[T, 24, 3]`` rad (prediction ``mu``, truth ``y``)
and, for σ, the total σ per component ``[T, 24, 3]`` rad.

* **MPJAE** (thesis): mean angle (deg) between predicted and true parent-relative rotation, per
  group of the 15 predicted joints — distal = shoulders and hips, tracking = knees, elbows and head,
  other = the rest (spine1–3, neck, collars) — Table 7.1.
* **σ calibration**: ``within_1sigma`` = fraction of exp-map components of the 15 predicted joints with
  |y − μ| ≤ σ (68.3 % for a calibrated Gaussian); ``spearman`` = rank correlation of σ with |y − μ|
  over the same components.
* **TransPose / PIP** (Yi et al. 2021, 2022, their ``evaluate.py``): the root rotation is set to identity
  and the 9 joints those papers ignore (``IGNORED_JOINTS``: pelvis, ankles, feet, wrists, hands — the
  joints our model does not predict either) are set to identity in prediction and truth; then global
  (root-relative) joint rotations by forward kinematics, and
  ``sip_err_deg`` = mean global rotation error of the hips and shoulders (joints 1, 2, 16, 17),
  ``ang_err_deg`` = mean global rotation error over all 24 joints (ignored joints inherit their
  parent's rotation, as there), ``pos_err_cm`` = mean joint position error (root at the origin, cm),
  ``jitter_m_s3`` = mean norm of the third time-derivative of the predicted joint positions (m/s³;
  the papers print it in units of 10² m/s³, i.e. divided by 100).
"""

from __future__ import annotations

import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_INDEX, JOINT_NAMES, MAJOR_JOINTS, N_JOINTS
from imocap.core.body.kinematics import forward_kinematics

#: Thesis Table 7.1 groups, as SMPL joint names.
GROUPS: dict[str, tuple[str, ...]] = {
    "distal": ("left_hip", "right_hip", "left_shoulder", "right_shoulder"),
    "tracking": ("left_knee", "right_knee", "left_elbow", "right_elbow", "head"),
}
GROUPS["other"] = tuple(JOINT_NAMES[j] for j in MAJOR_JOINTS if not any(JOINT_NAMES[j] in g for g in GROUPS.values()))
#: SMPL indices of each group.
GROUP_JOINTS: dict[str, list[int]] = {g: [JOINT_INDEX[n] for n in names] for g, names in GROUPS.items()}

#: TransPose/PIP: joints set to identity before evaluation (pelvis, ankles, feet, wrists, hands).
IGNORED_JOINTS: tuple[int, ...] = (0, 7, 8, 10, 11, 20, 21, 22, 23)
#: TransPose/PIP SIP joints: hips and shoulders (global rotation error).
SIP_JOINTS: tuple[int, ...] = (1, 2, 16, 17)

#: Thesis targets on synthetic test data (Table 7.1, 6-parameter model), deg; σ coverage 68 % ± 5 %.
THESIS_TARGETS_DEG = {"distal": 11.54, "tracking": 6.07, "other": 8.23}


def joint_angle_error_deg(mu: np.ndarray, y: np.ndarray) -> np.ndarray:
    """[..., J] deg: angle between the rotations of exp-maps mu and y [..., J, 3] rad."""
    return np.degrees(rot.angle_between(rot.from_rotvec(np.asarray(mu, float)), rot.from_rotvec(np.asarray(y, float))))


def mpjae_deg(mu: np.ndarray, y: np.ndarray) -> dict[str, float]:
    """MPJAE (deg) per thesis group and over all 15 predicted joints ('all15'); mu, y [T, 24, 3] rad."""
    ang = joint_angle_error_deg(mu, y)  # [T, 24]
    out = {g: float(ang[:, idx].mean()) for g, idx in GROUP_JOINTS.items()}
    out["all15"] = float(ang[:, list(MAJOR_JOINTS)].mean())
    return out


def mpjae_per_joint_deg(mu: np.ndarray, y: np.ndarray) -> dict[str, float]:
    """MPJAE (deg) of each of the 15 predicted joints by name."""
    ang = joint_angle_error_deg(mu, y)
    return {JOINT_NAMES[j]: float(ang[:, j].mean()) for j in MAJOR_JOINTS}


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman rank correlation of two equal-size arrays (average ranks for ties); NaN if one is constant."""
    from scipy.stats import rankdata

    ra = rankdata(np.ravel(a))
    rb = rankdata(np.ravel(b))
    if ra.std() == 0 or rb.std() == 0:
        return float("nan")
    return float(np.corrcoef(ra, rb)[0, 1])


def sigma_calibration(mu: np.ndarray, sigma: np.ndarray, y: np.ndarray, max_n: int = 2_000_000) -> dict[str, float]:
    """σ calibration over the 15 predicted joints' components: mu, sigma, y [T, 24, 3] rad.

    Returns within_1sigma, within_2sigma (fractions), spearman (σ vs |error|; on at most ``max_n``
    evenly strided components) and mean_sigma_deg."""
    j = list(MAJOR_JOINTS)
    err = np.abs(np.asarray(y, float)[:, j] - np.asarray(mu, float)[:, j]).ravel()
    sig = np.asarray(sigma, float)[:, j].ravel()
    step = max(1, err.size // max_n)
    return {
        "within_1sigma": float(np.mean(err <= sig)),
        "within_2sigma": float(np.mean(err <= 2 * sig)),
        "spearman": spearman(sig[::step], err[::step]),
        "mean_sigma_deg": float(np.degrees(sig.mean())),
    }


def _global(rotvec: np.ndarray, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    rv = np.array(rotvec, dtype=float)
    rv[:, list(IGNORED_JOINTS)] = 0.0
    return forward_kinematics(rot.from_rotvec(rv), offsets)


def transpose_metrics(mu: np.ndarray, y: np.ndarray, offsets: np.ndarray, rate_hz: float) -> dict[str, float]:
    """TransPose/PIP metrics (module doc): sip_err_deg, ang_err_deg, pos_err_cm, jitter_m_s3 (predicted)
    and jitter_truth_m_s3 (the truth's own, for reference). mu, y [T, 24, 3] rad; offsets [24, 3] m;
    rate_hz: frame rate of the sequence (jitter needs T ≥ 4, else NaN)."""
    qp, pp = _global(mu, offsets)
    qt, pt = _global(y, offsets)
    g = np.degrees(rot.angle_between(qp, qt))  # [T, 24]

    def jitter(p):
        if p.shape[0] < 4:
            return float("nan")
        d3 = (p[3:] - 3 * p[2:-1] + 3 * p[1:-2] - p[:-3]) * rate_hz**3
        return float(np.linalg.norm(d3, axis=-1).mean())

    return {
        "sip_err_deg": float(g[:, list(SIP_JOINTS)].mean()),
        "ang_err_deg": float(g.mean()),
        "pos_err_cm": float(100 * np.linalg.norm(pp - pt, axis=-1).mean()),
        "jitter_m_s3": jitter(pp),
        "jitter_truth_m_s3": jitter(pt),
    }


def evaluate(mu: np.ndarray, sigma: np.ndarray | None, y: np.ndarray, offsets: np.ndarray, rate_hz: float) -> dict:
    """Every metric of one sequence: {'mpjae_deg', 'sigma' (when sigma is given), 'transpose', 'frames'}."""
    mu, y = np.asarray(mu, float), np.asarray(y, float)
    if mu.shape != y.shape or mu.ndim != 3 or mu.shape[1:] != (N_JOINTS, 3):
        raise ValueError(f"pose metrics: prediction {mu.shape} and truth {y.shape} must both be [T, 24, 3]")
    out = {
        "frames": int(mu.shape[0]),
        "mpjae_deg": mpjae_deg(mu, y),
        "transpose": transpose_metrics(mu, y, offsets, rate_hz),
    }
    if sigma is not None:
        out["sigma"] = sigma_calibration(mu, sigma, y)
    return out


def evaluate_sequences(seqs: list[tuple]) -> dict:
    """Metrics over several sequences, each (mu, sigma | None, y, offsets, rate_hz) as :func:`evaluate`.

    MPJAE and σ calibration are computed on all frames pooled (Spearman over every component of every
    sequence); the TransPose/PIP metrics per sequence (own body and rate), then frame-weighted."""
    if not seqs:
        raise ValueError("pose metrics: no sequences to evaluate")
    mu = np.concatenate([s[0] for s in seqs])
    y = np.concatenate([s[2] for s in seqs])
    n = np.array([len(s[0]) for s in seqs], dtype=float)
    out: dict = {"frames": int(n.sum()), "sequences": len(seqs), "mpjae_deg": mpjae_deg(mu, y)}
    out["mpjae_deg_per_joint"] = mpjae_per_joint_deg(mu, y)
    if all(s[1] is not None for s in seqs):
        out["sigma"] = sigma_calibration(mu, np.concatenate([s[1] for s in seqs]), y)
    tp = [transpose_metrics(s[0], s[2], s[3], s[4]) for s in seqs]
    out["transpose"] = {
        k: float(np.nansum([ni * t[k] for ni, t in zip(n, tp, strict=True)]) / n[[np.isfinite(t[k]) for t in tp]].sum())
        for k in tp[0]
    }
    return out
