"""Which joints have learned limits, the twist axis of each, and (s1, s2, τ) of SMPL poses.

The twist axis of a joint is the coordinate axis (of the joint's own, child-side frame) closest to
the rest (T-pose) direction of the segment the joint rotates (:func:`imocap.core.body.skeleton.
rest_directions`): y for the legs, spine, neck and head; x for the collars, arms and hands; z for
the ankles and feet (the foot points forward). The table is in docs/limits.md. The pelvis (the
root: the body's global orientation) has no limits.
"""

from __future__ import annotations

import numpy as np

from imocap.core import rotations as rot
from imocap.core import swing_twist
from imocap.core.body.joints import JOINT_NAMES, N_JOINTS
from imocap.core.body.skeleton import rest_directions

#: SMPL joints with learned limits: every joint but the root (pelvis).
LIMITED_JOINTS: tuple[int, ...] = tuple(range(1, N_JOINTS))


def _twist_axes() -> dict[int, str]:
    dirs = rest_directions()
    return {j: "xyz"[int(np.argmax(np.abs(dirs[j])))] for j in LIMITED_JOINTS}


#: Twist axis ('x', 'y' or 'z') of each limited joint, keyed by SMPL joint index.
TWIST_AXIS: dict[int, str] = _twist_axes()


def joint_index(name: str) -> int:
    """SMPL index of a limited joint named ``name``; a clear error for the root or an unknown name."""
    if name not in JOINT_NAMES:
        raise ValueError(f"unknown joint {name!r}; SMPL joints: {', '.join(JOINT_NAMES)}")
    j = JOINT_NAMES.index(name)
    if j not in TWIST_AXIS:
        raise ValueError(f"joint {name!r} is the root and has no limits")
    return j


def swing_twist_of_poses(joint_rotvec: np.ndarray, joints: tuple[int, ...] = LIMITED_JOINTS) -> np.ndarray:
    """(s1, s2, τ) [T, 24, 3] rad of ``joints`` of poses ``joint_rotvec`` [T, 24, 3] (rad, parent-relative).

    Each limited joint is decomposed about its :data:`TWIST_AXIS` (thesis order, q = q_twist ⊗ q_swing);
    the rows of the root and of joints not asked for are NaN.
    """
    joint_rotvec = np.asarray(joint_rotvec, dtype=float)
    if joint_rotvec.ndim != 3 or joint_rotvec.shape[1:] != (N_JOINTS, 3):
        raise ValueError(f"joint_rotvec must have shape [T, {N_JOINTS}, 3], got {joint_rotvec.shape}")
    out = np.full(joint_rotvec.shape, np.nan)
    for axis in "xyz":
        group = [j for j in joints if TWIST_AXIS[j] == axis]
        if group:
            out[:, group] = swing_twist.to_swing_twist(rot.from_rotvec(joint_rotvec[:, group]), axis)
    return out
