"""Rest skeleton (T-pose) of the SMPL-style body, scaled from body height by anthropometric ratios.

Segment lengths are fractions of stature H after Drillis & Contini (1966) / Winter,
"Biomechanics and Motor Control of Human Movement", fig. 4.1 (e.g. thigh 0.245 H, shank
0.246 H, upper arm 0.186 H, forearm 0.146 H, shoulder width 0.259 H). SMPL frame: x to the
body's left, y up, z forward; the T-pose has arms along ±x and legs along −y.
"""

from __future__ import annotations

import numpy as np

from imocap.core.body.joints import JOINT_INDEX, N_JOINTS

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
