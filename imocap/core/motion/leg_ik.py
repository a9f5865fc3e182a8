"""Analytic leg inverse kinematics: hip, knee, ankle rotations that put a foot where it must be.

For standing exercises (squat, sit-to-stand, lunge, trunk bends, sway) the feet are planted and the
pelvis moves; the legs must follow. Each leg is a two-link chain (thigh, shank) with a hinge knee:
the hip–ankle distance fixes the knee flexion (law of cosines), the knee points the way the foot
points (the knee's flexion plane contains the foot's forward direction), and the ankle rotation
makes the foot take its required world orientation (flat, or heel raised).
"""

from __future__ import annotations

import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_INDEX

#: Smallest knee flexion the IK returns (rad): a fully straight knee is singular.
MIN_KNEE_FLEXION = np.deg2rad(0.5)


def solve_leg(
    q_world_pelvis: np.ndarray,
    root_pos: np.ndarray,
    ankle_world: np.ndarray,
    q_world_foot: np.ndarray,
    offsets: np.ndarray,
    side: str,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Hip, knee and ankle rotations (q_parent_from_joint, each [T, 4]) for one leg.

    q_world_pelvis: [T, 4] root rotation; root_pos: [T, 3] m; ankle_world: [T, 3] m, where the ankle
    joint must be; q_world_foot: [T, 4], required world orientation of the ankle joint frame (the
    foot); offsets: [24, 3] m rest offsets (thigh and shank along −y in the rest pose); side: 'left'
    or 'right'. Also returns the ankle's distance from its target [T] m (non-zero only when the target
    is out of reach, i.e. the leg would have to be longer than straight).
    """
    off = np.asarray(offsets, dtype=float)
    hip, knee, ankle = (JOINT_INDEX[f"{side}_{n}"] for n in ("hip", "knee", "ankle"))
    l1, l2 = float(np.linalg.norm(off[knee])), float(np.linalg.norm(off[ankle]))
    for j in (knee, ankle):
        if abs(off[j, 1]) < 0.99 * np.linalg.norm(off[j]):
            raise ValueError("leg IK expects thigh and shank along −y in the rest pose (SMPL T-pose)")
    qp = np.asarray(q_world_pelvis, dtype=float)
    hip_world = np.asarray(root_pos, dtype=float) + rot.rotate(qp, off[hip])
    d = rot.rotate(rot.conj(qp), np.asarray(ankle_world, dtype=float) - hip_world)  # pelvis frame
    L_raw = np.linalg.norm(d, axis=-1)
    L_max = np.sqrt(l1**2 + l2**2 + 2 * l1 * l2 * np.cos(MIN_KNEE_FLEXION))
    L = np.clip(L_raw, abs(l1 - l2) + 1e-3, L_max)
    e_d = d / np.maximum(L_raw, 1e-9)[..., None]
    kappa = np.pi - np.arccos(np.clip((l1**2 + l2**2 - L**2) / (2 * l1 * l2), -1.0, 1.0))
    beta = np.arccos(np.clip((l1**2 + L**2 - l2**2) / (2 * l1 * L), -1.0, 1.0))
    # The knee points along the foot's forward direction (its z axis), seen in the pelvis frame.
    f = rot.rotate(rot.conj(qp), rot.rotate(q_world_foot, [0.0, 0.0, 1.0]))
    f_perp = f - np.sum(f * e_d, axis=-1, keepdims=True) * e_d
    f_perp /= np.maximum(np.linalg.norm(f_perp, axis=-1, keepdims=True), 1e-9)
    x_leg = np.cross(-e_d, f_perp)
    R0 = np.stack([x_leg, -e_d, f_perp], axis=-1)  # columns: where rest x, y, z go (straight leg along d)
    zeros = np.zeros_like(beta)
    q_hip = rot.mul(rot.from_matrix(R0), rot.from_rotvec(np.stack([-beta, zeros, zeros], -1)))
    q_knee = rot.from_rotvec(np.stack([kappa, zeros, zeros], -1))
    q_shank_world = rot.mul(rot.mul(qp, q_hip), q_knee)
    q_ankle = rot.canonical(rot.mul(rot.conj(q_shank_world), q_world_foot))
    return q_hip, q_knee, q_ankle, np.abs(L_raw - L)


def ankle_for_foot(ball_world: np.ndarray, q_world_foot: np.ndarray, offsets: np.ndarray, side: str) -> np.ndarray:
    """[T, 3] m: ankle joint position for a foot whose toe joint (ball) is at ``ball_world`` [T, 3]
    with world orientation ``q_world_foot`` [T, 4] (a heel raise pivots about the ball)."""
    off = np.asarray(offsets, dtype=float)
    foot = JOINT_INDEX[f"{side}_foot"]
    return np.asarray(ball_world, dtype=float) - rot.rotate(q_world_foot, off[foot])
