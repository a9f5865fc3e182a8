"""Forward kinematics of the SMPL-style tree for whole sequences."""

from __future__ import annotations

import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.joints import N_JOINTS, PARENTS


def forward_kinematics(
    joint_q: np.ndarray, offsets: np.ndarray, root_pos: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Global joint rotations and positions from parent-relative rotations.

    joint_q: [..., 24, 4] q_parent_from_joint (joint 0: q_world_from_pelvis);
    offsets: [24, 3] or [..., 24, 3] m, rest-pose offset of each joint from its parent in the
    parent's frame; root_pos: [..., 3] m pelvis position (zero when None).
    Returns (q_world_from_joint [..., 24, 4], pos_world [..., 24, 3] m), in the frame the root
    rotation and position are expressed in (the SMPL world frame for a Motion).
    """
    joint_q = np.asarray(joint_q, dtype=float)
    batch = joint_q.shape[:-2]
    offsets = np.broadcast_to(np.asarray(offsets, dtype=float), (*batch, N_JOINTS, 3))
    q_world = np.empty_like(joint_q)
    pos = np.empty((*batch, N_JOINTS, 3))
    q_world[..., 0, :] = joint_q[..., 0, :]
    pos[..., 0, :] = 0.0 if root_pos is None else np.asarray(root_pos, dtype=float)
    for j in range(1, N_JOINTS):
        p = PARENTS[j]
        q_world[..., j, :] = rot.mul(q_world[..., p, :], joint_q[..., j, :])
        pos[..., j, :] = pos[..., p, :] + rot.rotate(q_world[..., p, :], offsets[..., j, :])
    return q_world, pos


def motion_kinematics(motion) -> tuple[np.ndarray, np.ndarray]:
    """forward_kinematics of a :class:`imocap.core.body.motion.Motion`: ([T,24,4], [T,24,3] m), SMPL world."""
    return forward_kinematics(motion.joint_quats(), motion.offsets, motion.root_pos)
