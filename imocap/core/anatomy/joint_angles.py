"""Joint angles between adjacent segments (thesis Fig. 5.5 Euler XYZ; ISB joint coordinate sequences).

A joint angle is the rotation of a child segment relative to its parent, read in *anatomical* frames
that coincide with the body axes when the subject stands in the anatomical neutral posture (upright,
arms hanging, palms toward the thighs: :data:`imocap.core.anatomy.reference.ANATOMICAL_NEUTRAL`), so
every angle is zero there (the thesis' zero pose). Two conventions:

* ``"XYZ"`` (Fig. 5.5): SMPL axes — X the body's left (flexion/extension), Y up (internal/external
  rotation), Z forward (abduction/adduction); intrinsic X–Y–Z for every joint.
* ``"ISB"`` (Wu et al. 2002, 2005): ISB axes — X anterior, Y superior, Z to the subject's right, on
  both sides (no mirroring; the left side's signs are in docs/conventions.md); per joint the ISB
  sequence: hip, knee, ankle, spine, neck Z–X–Y (flexion, adduction/abduction, axial rotation);
  shoulder (humerus relative to thorax) Y–X–Y (plane of elevation, elevation, axial rotation);
  clavicle Y–X–Z; elbow and wrist Z–X–Y.

:data:`JOINTS` is the table of adjacent pairs (parent segment, child segment; segments named by the
SMPL joint that rotates them). A joint is reported when both its segments carry a sensor; with the
default six sensors (pelvis, head, forearms, lower legs) no two are adjacent and the result is empty;
a 17-sensor (Xsens-style) suit gives hips, knees, ankles, trunk, neck, clavicles, shoulders, elbows
and wrists.

σ: the segments' orientation errors are taken as independent and isotropic with the per-segment σ
(rad), so the relative rotation's error is isotropic with σ_rel² = σ_parent² + σ_child²; each angle's
σ is σ_rel·‖∂angle/∂δθ‖ (numerical Jacobian, 3 perturbations), which grows near gimbal lock.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from imocap.core import rotations as rot
from imocap.core.anatomy import reference as ref

#: [4] q_smpl_from_isb: ISB X (anterior) = SMPL z, Y (up) = SMPL y, Z (right) = SMPL −x.
Q_SMPL_FROM_ISB = rot.from_matrix(np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]))

CONVENTIONS = ("ISB", "XYZ")


@dataclass(frozen=True)
class JointDef:
    """name: joint name (the child's SMPL joint, or a combined name); parent/child: segments (SMPL
    joint names); isb: the ISB Euler sequence (intrinsic, upper case)."""

    name: str
    parent: str
    child: str
    isb: str


def _sides(name: str, parent: str, child: str, isb: str) -> list[JointDef]:
    return [JointDef(name.format(s=s), parent.format(s=s), child.format(s=s), isb) for s in ("left", "right")]


#: Adjacent segment pairs, in a fixed order.
JOINTS: tuple[JointDef, ...] = tuple(
    _sides("{s}_hip", "pelvis", "{s}_hip", "ZXY")
    + _sides("{s}_knee", "{s}_hip", "{s}_knee", "ZXY")
    + _sides("{s}_ankle", "{s}_knee", "{s}_ankle", "ZXY")
    + [
        JointDef("spine1", "pelvis", "spine1", "ZXY"),
        JointDef("spine2", "spine1", "spine2", "ZXY"),
        JointDef("spine3", "spine2", "spine3", "ZXY"),
        JointDef("trunk", "pelvis", "spine3", "ZXY"),  # pelvis → thorax (T8) when the spine between is not worn
        JointDef("neck", "spine3", "neck", "ZXY"),
        JointDef("head", "neck", "head", "ZXY"),
        JointDef("neck_head", "spine3", "head", "ZXY"),  # thorax → head without a neck sensor
    ]
    + _sides("{s}_collar", "spine3", "{s}_collar", "YXZ")
    + _sides("{s}_shoulder", "spine3", "{s}_shoulder", "YXY")  # humerus relative to thorax (ISB)
    + _sides("{s}_elbow", "{s}_shoulder", "{s}_elbow", "ZXY")
    + _sides("{s}_wrist", "{s}_elbow", "{s}_wrist", "ZXY")
)


@dataclass
class JointAngleBlock:
    """joints: [J] names; sequences: [J] Euler order per joint; convention: "ISB" | "XYZ";
    angles: [T, J, 3] rad in each joint's sequence order; sigma: [T, J, 3] rad or None."""

    joints: tuple[str, ...]
    sequences: tuple[str, ...]
    convention: str
    angles: np.ndarray
    sigma: np.ndarray | None


def adjacent_joints(segments: Sequence[str]) -> list[JointDef]:
    """The rows of :data:`JOINTS` whose two segments are both in ``segments``."""
    have = set(segments)
    return [j for j in JOINTS if j.parent in have and j.child in have]


def q_segment_from_anatomical(segments: Sequence[str], convention: str = "ISB") -> np.ndarray:
    """[K, 4] the anatomical frame of each segment: the body axes (SMPL for "XYZ", ISB for "ISB") as
    seen by the segment when the subject stands in the anatomical neutral posture."""
    if convention not in CONVENTIONS:
        raise ValueError(f"anatomy: joint-angle convention {convention!r} is not one of {', '.join(CONVENTIONS)}")
    q_neutral = ref.i_pose_reference(segments, ref.ANATOMICAL_NEUTRAL)  # q_smpl_from_segment
    axes = Q_SMPL_FROM_ISB if convention == "ISB" else rot.IDENTITY
    return rot.mul(rot.conj(q_neutral), axes)


def joint_angles(
    q_world_from_segment: np.ndarray,
    segments: Sequence[str],
    sigma: np.ndarray | None = None,
    convention: str = "ISB",
) -> JointAngleBlock:
    """Angles of every adjacent pair present.

    q_world_from_segment: [T, K, 4]; segments: [K] SMPL joint names; sigma: [T, K] rad per-segment
    1-σ (or None); convention: "ISB" or "XYZ" (module docstring). Returns a :class:`JointAngleBlock`
    (J = 0 when no two segments are adjacent).
    """
    q = np.asarray(q_world_from_segment, dtype=float)
    segments = tuple(segments)
    if q.ndim != 3 or q.shape[1:] != (len(segments), 4):
        raise ValueError(f"anatomy: segment orientations have shape {q.shape}, expected [T, {len(segments)}, 4]")
    defs = adjacent_joints(segments)
    T = q.shape[0]
    seqs = tuple(j.isb if convention == "ISB" else "XYZ" for j in defs)
    if not defs:
        return JointAngleBlock((), (), convention, np.zeros((T, 0, 3)), None if sigma is None else np.zeros((T, 0, 3)))
    q_anat = rot.mul(q, q_segment_from_anatomical(segments, convention))  # [T, K, 4] q_world_from_anatomical
    ip = [segments.index(j.parent) for j in defs]
    ic = [segments.index(j.child) for j in defs]
    rel = rot.mul(rot.conj(q_anat[:, ip]), q_anat[:, ic])  # [T, J, 4] q_parent_from_child (anatomical)
    angles = np.empty((T, len(defs), 3))
    gain = np.empty((T, len(defs), 3))
    h = 1e-5
    for k, seq in enumerate(seqs):
        a = rot.as_euler(rel[:, k], seq)
        angles[:, k] = a
        J = np.empty((T, 3, 3))
        for m in range(3):
            d = np.zeros(3)
            d[m] = h
            ap = rot.as_euler(rot.mul(rel[:, k], rot.from_rotvec(d)), seq)
            J[:, :, m] = ref.wrap(ap - a) / h
        gain[:, k] = np.linalg.norm(J, axis=-1)
    sig = None
    if sigma is not None:
        s = np.asarray(sigma, dtype=float)
        s_rel = np.sqrt(s[:, ip] ** 2 + s[:, ic] ** 2)
        sig = np.minimum(s_rel[..., None] * gain, np.pi)
    return JointAngleBlock(tuple(j.name for j in defs), seqs, convention, angles, sig)
