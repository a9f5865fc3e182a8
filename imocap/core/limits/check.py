"""Fractions of mocap frames whose joints the learned limits judge valid (``imocap limits check``)."""

from __future__ import annotations

import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_NAMES


def valid_fractions(joints: tuple[int, ...], valid: np.ndarray, key: str = "valid_fraction_map") -> dict:
    """Report of a validity table ``valid`` [T, len(joints)] bool of SMPL ``joints``: per joint and over all.

    Returns {"joints": {name: {key: f}}, "all": {key: f over every joint and frame}}, plus
    all.frames_all_joints_valid (fraction of frames with every joint valid) for the maps' key.
    """
    if valid.ndim != 2 or valid.shape[1] != len(joints):
        raise ValueError(f"validity table must be [T, {len(joints)}], got {valid.shape}")
    if len(valid) == 0:
        raise ValueError("no frames to check")
    report = {"joints": {JOINT_NAMES[j]: {key: float(valid[:, m].mean())} for m, j in enumerate(joints)}}
    report["all"] = {key: float(valid.mean())}
    if key == "valid_fraction_map":
        report["all"]["frames_all_joints_valid"] = float(valid.all(1).mean())
    return report


def merge_reports(a: dict, b: dict) -> dict:
    """``a`` with the per-joint and overall entries of ``b`` added (same structure as valid_fractions)."""
    for name, entry in b["joints"].items():
        a["joints"].setdefault(name, {}).update(entry)
    a["all"].update(b["all"])
    return a


def corrupt_poses(joint_rotvec: np.ndarray, joints: tuple[int, ...], angle_deg: float, seed: int = 0) -> np.ndarray:
    """Copy of poses [T, 24, 3] rad with each of ``joints`` turned by ``angle_deg`` about a random axis.

    The extra rotation is applied in the joint's child frame (q ← q ⊗ exp(angle·u), u uniform on the
    sphere, one per frame and joint, seeded): a controlled way to push joints out of their range.
    """
    rng = np.random.default_rng(seed)
    out = np.array(joint_rotvec, dtype=float)
    axes = rng.normal(size=(len(out), len(joints), 3))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    kick = rot.from_rotvec(axes * np.radians(angle_deg))
    for m, j in enumerate(joints):
        out[:, j] = rot.as_rotvec(rot.mul(rot.from_rotvec(out[:, j]), kick[:, m]))
    return out
