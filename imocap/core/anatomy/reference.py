"""The I-pose reference: every segment's orientation in the body frame when the subject stands still.

Thesis §5.5.1 defines the limb frames to be aligned with the world in the zero (I-) pose. Our
segment frames are the SMPL joint frames (x to the body's left, y up, z forward in the T-pose), so in
the I-pose they are *not* all aligned: the arms hang (rotated 90° about z from the T-pose), knees and
elbows are slightly flexed. The reference orientations therefore come from the body model, never
from a hard-coded table: :func:`imocap.core.motion.standing.neutral_stance` of a
:class:`~imocap.core.motion.subject.Subject` (the same pose :func:`~imocap.core.motion.standing.i_pose`
holds), read at each sensor's segment.

Functional axes (eq. 5.4): the straight-leg hip swing, the straight-arm shoulder swing and the
forward trunk bend all rotate about the body's left–right axis, SMPL x.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_INDEX
from imocap.core.body.motion import Q_ENU_FROM_SMPL
from imocap.core.motion.standing import neutral_stance
from imocap.core.motion.subject import Subject

#: [3] up in the SMPL body frame.
UP_SMPL = np.array([0.0, 1.0, 0.0])
#: [3] the body's left–right axis in the SMPL frame: the axis of every functional movement.
LATERAL_SMPL = np.array([1.0, 0.0, 0.0])
#: [3] up in the ENU world.
UP_WORLD = np.array([0.0, 0.0, 1.0])

#: The anatomical neutral posture (ISB): straight, arms hanging, no habitual lean or flexion.
ANATOMICAL_NEUTRAL = Subject(arm_hang_deg=0.0, elbow_rest_deg=0.0, trunk_lean_deg=0.0, knee_rest_deg=0.0)


@lru_cache(maxsize=64)
def _stance(subject: Subject) -> np.ndarray:
    return neutral_stance(subject)["q_world"]  # [24, 4] q_smpl_from_joint


def i_pose_reference(segments: Sequence[str], subject: Subject | None = None) -> np.ndarray:
    """[K, 4] q_smpl_from_segment of the named segments (SMPL joint names) in the I-pose.

    subject: the person (rest angles of elbows, knees, trunk lean and arm hang); None uses the
    nominal :class:`Subject` (1.75 m, elbows 8°, knees 3°, trunk lean 2°, arms 2° out). The frame is
    the SMPL body frame of a subject facing +z; heading is added by the calibration.
    """
    subject = Subject() if subject is None else subject
    q = _stance(subject)
    unknown = [s for s in segments if s not in JOINT_INDEX]
    if unknown:
        raise ValueError(f"anatomy: unknown segment(s) {', '.join(unknown)} (segments are SMPL joint names)")
    return q[[JOINT_INDEX[s] for s in segments]].copy()


def heading_rotation(psi: np.ndarray | float) -> np.ndarray:
    """[..., 4] rotation about ENU up by psi (rad, counter-clockwise seen from above)."""
    psi = np.asarray(psi, dtype=float)
    out = np.zeros((*psi.shape, 4))
    out[..., 0] = np.cos(0.5 * psi)
    out[..., 3] = np.sin(0.5 * psi)
    return out


def heading_of(q: np.ndarray) -> np.ndarray:
    """[...] rad, the twist about ENU up (z) of rotations q [..., 4] (swing–twist, twist first)."""
    q = np.asarray(q, dtype=float)
    return wrap(2.0 * np.arctan2(q[..., 3], q[..., 0]))


def wrap(a: np.ndarray | float) -> np.ndarray:
    """Angles wrapped to (−π, π] (rad), same shape."""
    return -((-np.asarray(a, dtype=float) + np.pi) % (2 * np.pi) - np.pi)


def world_from_body(psi: float) -> np.ndarray:
    """[4] q_world_from_smpl of a subject whose SMPL +z faces heading psi (rad) from north (ENU)."""
    return rot.mul(heading_rotation(psi), Q_ENU_FROM_SMPL)
