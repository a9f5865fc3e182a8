"""The pose file (npz) written by ``imocap pose run`` and ``imocap pipeline run``, read by ``imocap plot pose``.

| key | dtype, shape | unit | meaning |
|---|---|---|---|
| ``t_ns`` | int64 [T] | ns | hub time of each frame |
| ``joint_rotvec`` | float64 [T, 24, 3] | rad | SMPL parent-relative exp-maps (joint 0: root in the SMPL world) |
| ``sigma_aleatoric``, ``sigma_epistemic`` | float64 [T, 24, 3] | rad | 1-σ per component; total σ = √(σ_a² + σ_e²) |
| ``flags`` | uint32 [T] | — | PoseFlag bits (imocap.core.pose.online.PoseFlag) |
| ``uncertain_joints`` | uint32 [T] | — | bit j: joint j's total σ exceeds the flag threshold |
| ``model_id`` | str [] | — | the model's id (model.json) |

``imocap pipeline run`` adds ``calibration_end_ns`` (int64 [], the last sample of the calibration
window) and, for a recording with truth, ``truth_joint_rotvec`` [T, 24, 3] rad on the same frames.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from imocap.core.pose.online import PoseFrames

POSE_KEYS = ("t_ns", "joint_rotvec", "sigma_aleatoric", "sigma_epistemic")


def save_pose(path: str | Path, frames: PoseFrames, model_id: str, **extra: np.ndarray) -> Path:
    """Write ``frames`` (and ``extra`` arrays) as a compressed pose file; returns the path."""
    path = Path(path)
    sa, se = frames.sigmas()
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as f:
        np.savez_compressed(
            f,
            t_ns=frames.t_ns,
            joint_rotvec=frames.joint_rotvec(),
            sigma_aleatoric=sa,
            sigma_epistemic=se,
            flags=frames.all_flags(),
            uncertain_joints=frames.uncertain(),
            model_id=np.array(model_id),
            **extra,
        )
    return path


def load_pose(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of a pose file by key; ValueError saying what is wrong for anything else."""
    import zipfile

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path} does not exist")
    if not zipfile.is_zipfile(path):
        raise ValueError(f"{path} is not a pose file (not an npz archive; 'imocap pose run' writes one)")
    with np.load(path, allow_pickle=False) as z:
        out = {k: z[k] for k in z.files}
    missing = [k for k in POSE_KEYS if k not in out]
    if missing:
        raise ValueError(
            f"{path} is not a pose file: it lacks {', '.join(missing)} ('imocap pose run' or "
            "'imocap pipeline run' writes one)"
        )
    T = out["t_ns"].shape[0]
    for k in POSE_KEYS[1:]:
        if out[k].shape != (T, 24, 3):
            raise ValueError(f"{path}: {k} has shape {out[k].shape}, expected [T, 24, 3] = {(T, 24, 3)}")
    return out
