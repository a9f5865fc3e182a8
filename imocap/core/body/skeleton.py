"""Rest skeleton (T-pose) of the SMPL-style body, scaled from body height by anthropometric ratios.

Segment lengths are fractions of stature H after Drillis & Contini (1966) / Winter,
"Biomechanics and Motor Control of Human Movement", fig. 4.1 (e.g. thigh 0.245 H, shank
0.246 H, upper arm 0.186 H, forearm 0.146 H, shoulder width 0.259 H). SMPL frame: x to the
body's left, y up, z forward; the T-pose has arms along ±x and legs along −y.
"""

from __future__ import annotations

import numpy as np

from imocap.core.body.joints import JOINT_INDEX, JOINT_NAMES, N_JOINTS, PARENTS

#: Offset of each joint from its parent in the T-pose, as fractions of stature, for the LEFT side
#: and the midline; right-side joints mirror x. Keys are SMPL joint names.
_RATIOS: dict[str, tuple[float, float, float]] = {
    "left_hip": (0.055, -0.030, 0.0),
    "spine1": (0.0, 0.065, -0.005),
    "left_knee": (0.0, -0.245, 0.0),
    "spine2": (0.0, 0.075, 0.0),
    "left_ankle": (0.0, -0.246, 0.0),
    "spine3": (0.0, 0.030, 0.0),
    "left_foot": (0.0, -0.025, 0.065),
    "neck": (0.0, 0.140, 0.0),
    "left_collar": (0.040, 0.080, 0.0),
    "head": (0.0, 0.050, 0.005),
    "left_shoulder": (0.090, 0.030, 0.0),
    "left_elbow": (0.186, 0.0, 0.0),
    "left_wrist": (0.146, 0.0, 0.0),
    "left_hand": (0.060, 0.0, 0.0),
}

#: Pelvis (root) height above the floor in the T-pose, fraction of stature.
PELVIS_HEIGHT_RATIO = 0.530 + 0.030  # hip joint height (0.530 H) + pelvis-to-hip drop

DEFAULT_HEIGHT_M = 1.75


def rest_offsets(height_m: float = DEFAULT_HEIGHT_M) -> np.ndarray:
    """[24, 3] m: T-pose offset of each joint from its parent, for a body of stature ``height_m``."""
    if not 0.5 <= height_m <= 2.5:
        raise ValueError(f"body height {height_m} m is outside 0.5–2.5 m")
    off = np.zeros((N_JOINTS, 3))
    for name, ratio in _RATIOS.items():
        r = np.asarray(ratio) * height_m
        off[JOINT_INDEX[name]] = r
        if name.startswith("left_"):
            off[JOINT_INDEX["right_" + name[5:]]] = r * np.array([-1.0, 1.0, 1.0])
    return off


def pelvis_height(height_m: float = DEFAULT_HEIGHT_M) -> float:
    """m, pelvis joint height above the floor when standing in the rest pose."""
    return PELVIS_HEIGHT_RATIO * height_m


#: The child joint whose rest offset gives the direction of the segment a joint rotates, for the
#: joints with several children (pelvis, spine3); joints with one child use it.
SEGMENT_CHILD: dict[str, str] = {"pelvis": "spine1", "spine3": "neck"}

#: Rest (T-pose) direction of the segment of each leaf joint, SMPL frame (x left, y up, z forward):
#: toes point forward, the head up, the hands outward along the arms.
LEAF_DIRECTIONS: dict[str, tuple[float, float, float]] = {
    "left_foot": (0.0, 0.0, 1.0),
    "right_foot": (0.0, 0.0, 1.0),
    "head": (0.0, 1.0, 0.0),
    "left_hand": (1.0, 0.0, 0.0),
    "right_hand": (-1.0, 0.0, 0.0),
}


def segment_child(joint: int) -> int | None:
    """Index of the child joint that defines the direction of joint ``joint``'s segment (None for leaves)."""
    name = JOINT_NAMES[joint]
    if name in SEGMENT_CHILD:
        return JOINT_INDEX[SEGMENT_CHILD[name]]
    kids = [j for j, p in enumerate(PARENTS) if p == joint]
    return kids[0] if len(kids) == 1 else None


def rest_directions() -> np.ndarray:
    """[24, 3] unit vectors: direction of the segment each joint rotates, in the T-pose (SMPL frame).

    The direction of the offset to :func:`segment_child`, or ``LEAF_DIRECTIONS`` for leaf joints.
    Independent of stature. Mocap mapping derives its rest-pose corrections from these.
    """
    off = rest_offsets()
    out = np.zeros((N_JOINTS, 3))
    for j, name in enumerate(JOINT_NAMES):
        c = segment_child(j)
        v = np.asarray(LEAF_DIRECTIONS[name]) if c is None else off[c]
        out[j] = v / np.linalg.norm(v)
    return out
