"""Clinical joint angles (ISB) of predicted poses, with 1-σ from the pose's own per-joint σ.

A PoseFrame holds parent-relative exp-maps of the SMPL joints (``joint_rotvec`` [24, 3] rad) and their 1-σ per
component. The clinician reads flexion/extension, abduction/adduction and axial rotation instead: the ISB joint
coordinate sequences of :mod:`imocap.core.anatomy.joint_angles` (hip, knee, ankle, spine, neck Z–X–Y; shoulder
Y–X–Y; elbow, wrist Z–X–Y), zero in the anatomical neutral posture. The angles are read exactly as the anatomy
service reads them from segment orientations: forward kinematics gives every segment's orientation, each is
turned into its anatomical frame, and the child's rotation relative to its parent is decomposed.

σ: each exp-map component of every SMPL joint between the two segments (the child's, and the collar's for a
shoulder read from the thorax) is taken as an independent error of its σ; each angle's σ is
√(Σ (∂angle/∂r)² σ_r²) with the derivatives by central differences (linearised: it grows near gimbal lock and
is capped at π).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from imocap.core import rotations as rot
from imocap.core.anatomy import joint_angles as ja
from imocap.core.anatomy.reference import wrap
from imocap.core.body.joints import JOINT_INDEX, JOINT_NAMES, PARENTS
from imocap.core.body.kinematics import forward_kinematics
from imocap.core.body.skeleton import rest_offsets

#: The joints a clinician reads from a pose, in display order (names in imocap.core.anatomy.joint_angles.JOINTS).
CLINICAL_JOINTS: tuple[str, ...] = (
    "left_knee",
    "right_knee",
    "left_hip",
    "right_hip",
    "left_elbow",
    "right_elbow",
    "left_shoulder",
    "right_shoulder",
    "trunk",
    "neck_head",
)

#: Clinical name of each angle of an ISB sequence (Wu et al. 2002, 2005).
ANGLE_NAMES: dict[str, tuple[str, str, str]] = {
    "ZXY": ("flexion/extension", "abduction/adduction", "axial rotation"),
    "YXY": ("plane of elevation", "elevation", "axial rotation"),
    "YXZ": ("protraction/retraction", "elevation/depression", "axial rotation"),
}

_STEP = 1e-4  # rad, central-difference step on an exp-map component


@dataclass(frozen=True)
class ClinicalAngles:
    """joints: [J] names; sequences: [J] ISB Euler sequences; names: [J] × 3 clinical angle names;
    angles, sigma: [T, J, 3] rad in each joint's sequence order."""

    joints: tuple[str, ...]
    sequences: tuple[str, ...]
    names: tuple[tuple[str, str, str], ...]
    angles: np.ndarray
    sigma: np.ndarray


def _chain(parent: str, child: str) -> list[int]:
    """SMPL joints whose rotations lie between segment ``parent`` and segment ``child`` (child first)."""
    out, j = [], JOINT_INDEX[child]
    while j != JOINT_INDEX[parent]:
        if j <= 0:
            raise ValueError(f"clinical angles: {parent} is not an ancestor of {child}")
        out.append(j)
        j = PARENTS[j]
    return out


def _definition(name: str) -> ja.JointDef:
    for d in ja.JOINTS:
        if d.name == name:
            return d
    known = ", ".join(d.name for d in ja.JOINTS)
    raise ValueError(f"clinical angles: unknown joint {name!r}; known: {known}")


def _relative(q_local: np.ndarray, chain: list[int], a_parent: np.ndarray, a_child: np.ndarray) -> np.ndarray:
    """[T, 4] child-relative-to-parent rotation in anatomical frames from the local rotations of ``chain``."""
    q = a_child
    for j in chain:  # child first: q_parent_from_child = q_j(top) ... q_j(child)
        q = rot.mul(q_local[:, j], q)
    return rot.mul(rot.conj(a_parent), q)


def pose_joint_angles(
    joint_rotvec: np.ndarray, sigma: np.ndarray | None = None, joints: Sequence[str] = CLINICAL_JOINTS
) -> ClinicalAngles:
    """ISB angles of ``joints`` for T poses.

    joint_rotvec: [T, 24, 3] rad parent-relative exp-maps (SMPL order); sigma: [T, 24, 3] rad total 1-σ per
    component (√(σ_a² + σ_e²)), or None (σ is then NaN). Returns :class:`ClinicalAngles` (rad).
    """
    rv = np.asarray(joint_rotvec, dtype=float)
    if rv.ndim != 3 or rv.shape[1:] != (len(JOINT_NAMES), 3):
        raise ValueError(f"clinical angles: joint_rotvec has shape {rv.shape}, expected [T, 24, 3]")
    T = rv.shape[0]
    defs = [_definition(n) for n in joints]
    segs = sorted({d.parent for d in defs} | {d.child for d in defs})
    anat = dict(zip(segs, ja.q_segment_from_anatomical(segs, "ISB"), strict=True))  # q_segment_from_anatomical
    q_local = rot.from_rotvec(rv)
    angles = np.empty((T, len(defs), 3))
    var = np.zeros((T, len(defs), 3))
    sig = None if sigma is None else np.asarray(sigma, dtype=float).reshape(T, len(JOINT_NAMES), 3)
    for k, d in enumerate(defs):
        chain = _chain(d.parent, d.child)
        a_p, a_c = np.broadcast_to(anat[d.parent], (T, 4)), np.broadcast_to(anat[d.child], (T, 4))
        angles[:, k] = rot.as_euler(_relative(q_local, chain, a_p, a_c), d.isb)
        if sig is None:
            continue
        for j in chain:
            for m in range(3):
                dv = np.zeros(3)
                dv[m] = _STEP
                plus, minus = q_local.copy(), q_local.copy()
                plus[:, j] = rot.from_rotvec(rv[:, j] + dv)
                minus[:, j] = rot.from_rotvec(rv[:, j] - dv)
                a_plus = rot.as_euler(_relative(plus, chain, a_p, a_c), d.isb)
                a_minus = rot.as_euler(_relative(minus, chain, a_p, a_c), d.isb)
                grad = wrap(a_plus - a_minus) / (2 * _STEP)
                var[:, k] += (grad * sig[:, j, m : m + 1]) ** 2
    sigma_out = np.full_like(angles, np.nan) if sig is None else np.minimum(np.sqrt(var), np.pi)
    seqs = tuple(d.isb for d in defs)
    return ClinicalAngles(tuple(joints), seqs, tuple(ANGLE_NAMES[s] for s in seqs), angles, sigma_out)


def skeleton_description(height_m: float | None = None) -> dict:
    """The body model for a viewer: joint ``names`` [24], ``parents`` [24] (−1 root), rest ``offsets`` [24][3] m
    of each joint from its parent in the parent's frame (SMPL frame: x the body's left, y up, z forward)."""
    offsets = rest_offsets() if height_m is None else rest_offsets(height_m)
    return {"names": list(JOINT_NAMES), "parents": list(PARENTS), "offsets": np.round(offsets, 4).tolist()}


def joint_positions(joint_rotvec: np.ndarray) -> np.ndarray:
    """[T, 24, 3] m joint positions of poses (pelvis at the origin, SMPL frame), for tests and pictures."""
    rv = np.asarray(joint_rotvec, dtype=float)
    return forward_kinematics(rot.from_rotvec(rv), rest_offsets())[1]
