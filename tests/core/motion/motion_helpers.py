"""Shared helpers for the procedural-motion tests."""

from __future__ import annotations

import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.kinematics import motion_kinematics
from imocap.core.motion.ground import contact_positions

#: Durations that give each generator a few repetitions (s).
SECONDS = {"functional_calibration": 30.0, "mixed": 40.0, "walk": 12.0, "clinic_session": 40.0}


def seconds_for(name: str) -> float:
    return SECONDS.get(name, 10.0)


def joint_speed_deg_s(motion) -> np.ndarray:
    """[T-1, 24] deg/s: rotation angle between consecutive frames of each joint, times the rate."""
    q = motion.joint_quats()
    return np.rad2deg(rot.angle_between(q[1:], q[:-1])) * motion.rate_hz


def contacts(motion, subject) -> np.ndarray:
    """[T, 6, 3] m world positions of the foot contact points (heel, ball, toe; left then right)."""
    qw, pos = motion_kinematics(motion)
    return contact_positions(qw, pos, motion.offsets, subject.pelvis_height_m)
