"""Retargeting a motion to our segment lengths.

Joint rotations are kept as they are (after mapping they already express the motion on our
T-pose, see :mod:`imocap.core.mocap.mapping`); the rest offsets are replaced by ours
(:func:`imocap.core.body.skeleton.rest_offsets` for a stature, or any [24, 3]); the root
translation is scaled by the ratio of leg lengths, so steps and the pelvis height above the floor
scale with the legs that make them (feet stay near the floor, stride lengths stay plausible).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from imocap.core.body.joints import JOINT_INDEX
from imocap.core.body.motion import Motion
from imocap.core.body.skeleton import rest_offsets

_LEGS = (("left_hip", "left_knee", "left_ankle"), ("right_hip", "right_knee", "right_ankle"))


def leg_length(offsets: np.ndarray) -> float:
    """m: rest height of the pelvis joint above the ankles (mean of both legs) for offsets [24, 3] m.

    The vertical drop pelvis → hip → knee → ankle in the T-pose (SMPL y up).
    """
    off = np.asarray(offsets, dtype=float)
    drops = [-sum(off[JOINT_INDEX[n], 1] for n in leg) for leg in _LEGS]
    L = float(np.mean(drops))
    if L <= 0:
        raise ValueError(f"offsets give a leg length of {L:.3f} m; legs must point down (−y) in the rest pose")
    return L


def retarget(motion: Motion, height_m: float | None = None, offsets: np.ndarray | None = None) -> Motion:
    """The motion on a body of stature ``height_m`` (m) or with the given offsets [24, 3] m.

    Keeps ``joint_rotvec``; replaces ``offsets``; scales ``root_pos`` by leg_length(new) /
    leg_length(old). ``meta["retarget_scale"]`` records the factor.
    """
    if (height_m is None) == (offsets is None):
        raise ValueError("retarget needs exactly one of height_m (m) or offsets ([24, 3] m)")
    new = rest_offsets(height_m) if offsets is None else np.asarray(offsets, dtype=float)
    scale = leg_length(new) / leg_length(motion.offsets)
    meta = {**motion.meta, "retarget_scale": motion.meta.get("retarget_scale", 1.0) * scale}
    if height_m is not None:
        meta["height_m"] = float(height_m)
    return replace(motion, root_pos=motion.root_pos * scale, offsets=new.copy(), meta=meta)
