"""Small analytic motions for the simulator tests (no procedural-motion or mocap dependency)."""

from __future__ import annotations

import numpy as np

from imocap.core.body.joints import JOINT_INDEX
from imocap.core.body.motion import Motion
from imocap.core.body.skeleton import pelvis_height, rest_offsets


def static_pose(seconds: float = 2.0, rate_hz: float = 60.0) -> Motion:
    """A body standing still in an A-pose-like posture (arms 60° down, knees slightly bent)."""
    n = int(round(seconds * rate_hz)) + 1
    rv = np.zeros((n, 24, 3))
    rv[:, JOINT_INDEX["left_shoulder"], 2] = -1.0
    rv[:, JOINT_INDEX["right_shoulder"], 2] = 1.0
    rv[:, JOINT_INDEX["left_knee"], 0] = 0.2
    rv[:, JOINT_INDEX["right_knee"], 0] = 0.2
    root = np.tile([0.0, pelvis_height(), 0.0], (n, 1))
    return Motion("static", rate_hz, rv, root, rest_offsets())


def spinning_pelvis(rate_rad_s: float = 1.5, seconds: float = 3.0, rate_hz: float = 60.0) -> Motion:
    """Pelvis turning about the vertical (SMPL y) at a constant rate, standing in place."""
    n = int(round(seconds * rate_hz)) + 1
    t = np.arange(n) / rate_hz
    rv = np.zeros((n, 24, 3))
    rv[:, 0, 1] = rate_rad_s * t  # an exp-map past π is still the rotation by that angle
    root = np.tile([0.0, pelvis_height(), 0.0], (n, 1))
    return Motion("spin", rate_hz, rv, root, rest_offsets())


def swinging_forearm(
    amp_rad: float = 0.8, freq_hz: float = 1.0, seconds: float = 3.0, rate_hz: float = 120.0
) -> Motion:
    """Left elbow flexing sinusoidally about the SMPL y axis (arm in T-pose), everything else still."""
    n = int(round(seconds * rate_hz)) + 1
    t = np.arange(n) / rate_hz
    rv = np.zeros((n, 24, 3))
    rv[:, JOINT_INDEX["left_elbow"], 1] = amp_rad * np.sin(2 * np.pi * freq_hz * t)
    root = np.tile([0.0, pelvis_height(), 0.0], (n, 1))
    return Motion("swing", rate_hz, rv, root, rest_offsets())


def lively(seconds: float = 10.5, rate_hz: float = 60.0) -> Motion:
    """Everything moving at once: the pelvis turns, bobs and walks forward, limbs swing at several frequencies."""
    n = int(round(seconds * rate_hz)) + 1
    t = np.arange(n) / rate_hz
    rv = np.zeros((n, 24, 3))
    rv[:, 0] = np.stack([0.2 * np.sin(2 * np.pi * 0.5 * t), 0.5 * t, 0.1 * np.cos(2 * np.pi * 0.3 * t)], -1)
    rv[:, JOINT_INDEX["left_elbow"], 1] = 0.8 * np.sin(2 * np.pi * 1.0 * t)
    rv[:, JOINT_INDEX["right_elbow"], 1] = -0.6 * np.sin(2 * np.pi * 1.3 * t) - 0.3
    rv[:, JOINT_INDEX["left_shoulder"], 2] = -1.2 + 0.5 * np.sin(2 * np.pi * 0.8 * t)
    rv[:, JOINT_INDEX["right_shoulder"], 0] = 0.4 * np.sin(2 * np.pi * 0.9 * t)
    rv[:, JOINT_INDEX["left_knee"], 0] = 0.6 + 0.6 * np.sin(2 * np.pi * 1.2 * t)
    rv[:, JOINT_INDEX["right_knee"], 0] = 0.6 - 0.6 * np.sin(2 * np.pi * 1.2 * t)
    rv[:, JOINT_INDEX["neck"], 1] = 0.5 * np.sin(2 * np.pi * 0.4 * t)
    rv[:, JOINT_INDEX["head"], 0] = 0.2 * np.sin(2 * np.pi * 0.7 * t)
    root = np.stack([0 * t, pelvis_height() + 0.02 * np.sin(2 * np.pi * 2 * t), 1.2 * t], -1)
    return Motion("lively", rate_hz, rv, root, rest_offsets())
