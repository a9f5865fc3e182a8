"""Ideal (error-free) MIMU signals from exact sensor kinematics: thesis eq. 3.1–3.3 without S, b, w.

accelerometer = specific force f = a − g (a: second derivative of the sensor position, g: gravity
vector, (0, 0, −9.81) m/s² in ENU), rotated into the sensor frame: at rest it reads +9.81 m/s²
along world up. gyroscope = angular rate of the sensor in its own frame. magnetometer = local
field in the sensor frame.
"""

from __future__ import annotations

import numpy as np

from imocap.core import rotations as rot

#: Standard gravity used by default (m/s²); docs/conventions.md quotes 9.81.
GRAVITY = 9.81


def specific_force(acc_world: np.ndarray, q_world_from_sensor: np.ndarray, gravity: float = GRAVITY) -> np.ndarray:
    """Accelerometer reading of a moving sensor.

    acc_world: [..., 3] m/s², second derivative of the sensor's ENU position; q_world_from_sensor:
    [..., 4]; gravity: m/s² (magnitude, pointing down). Returns [..., 3] m/s² in the sensor frame.
    """
    f_world = np.asarray(acc_world, dtype=float) + np.array([0.0, 0.0, gravity])
    return rot.rotate(rot.conj(q_world_from_sensor), f_world)


def body_rate(omega_world: np.ndarray, q_world_from_sensor: np.ndarray) -> np.ndarray:
    """Gyroscope reading: angular rate omega_world [..., 3] rad/s (world axes) in the sensor frame [..., 3]."""
    return rot.rotate(rot.conj(q_world_from_sensor), omega_world)


def field_in_sensor(field_world: np.ndarray, q_world_from_sensor: np.ndarray) -> np.ndarray:
    """Magnetometer reading: local field [..., 3] µT (ENU) in the sensor frame [..., 3] µT."""
    return rot.rotate(rot.conj(q_world_from_sensor), field_world)
