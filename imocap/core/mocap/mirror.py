"""Left/right mirroring of a motion across the body's sagittal plane (SMPL x = 0).

Mirror map M = diag(−1, 1, 1) (x is the body's left in the SMPL frame). A point p becomes M p; a
rotation R becomes M R M, whose exp-map is (vx, −vy, −vz) (an axial vector flips with the
determinant); left and right joints swap (:data:`imocap.core.body.joints.MIRROR`). Offsets mirror
and swap too, so forward kinematics of the mirrored motion is the mirror image of the original's,
joint for joint, and mirroring twice gives the original exactly.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from imocap.core.body.joints import MIRROR
from imocap.core.body.motion import Motion

_POINT = np.array([-1.0, 1.0, 1.0])
_AXIAL = np.array([1.0, -1.0, -1.0])
_MIRROR = list(MIRROR)


def mirror_points(p: np.ndarray) -> np.ndarray:
    """Mirror positions [..., 3] (m) across the SMPL sagittal plane x = 0."""
    return np.asarray(p, dtype=float) * _POINT


def mirror_rotvec(v: np.ndarray) -> np.ndarray:
    """Exp-maps [..., 3] of M R M for the rotations R with exp-maps v."""
    return np.asarray(v, dtype=float) * _AXIAL


def mirror_motion(motion: Motion) -> Motion:
    """The mirror-image motion: a left-arm raise becomes a right-arm raise. [T, 24, 3] in, same out."""
    return replace(
        motion,
        name=motion.name + "~mirrored" if not motion.name.endswith("~mirrored") else motion.name[: -len("~mirrored")],
        joint_rotvec=mirror_rotvec(motion.joint_rotvec[:, _MIRROR]),
        root_pos=mirror_points(motion.root_pos),
        offsets=mirror_points(motion.offsets[_MIRROR]),
        meta={**motion.meta, "mirrored": not motion.meta.get("mirrored", False)},
    )
