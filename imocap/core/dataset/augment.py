"""Augmentations for pose-training sequences (thesis §7.4.1, §7.6.9), deterministic by generator.

Motion-level: random heading (a rotation of the whole motion about the vertical axis).
Sensor-level, on sensor orientations ``q_world_from_sensor`` [T, S, 4] (ENU): white and impulse
orientation noise, the yaw drift of §7.4.1 (a small random bias integrated over time, one per
sensor) and the magnetic interference of §7.6.9 (a transient yaw error while a sensor passes a
disturbance). Yaw is a rotation about world up (ENU z), applied on the world side:
``q' = q_yaw ⊗ q``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.motion import Motion

_UP_SMPL = np.array([0.0, 1.0, 0.0])
_UP_ENU = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class SensorAugmentParams:
    """Sizes of the sensor-orientation augmentations.

    noise_deg: 1-σ white orientation noise per axis (deg); impulse_prob: chance per sample and
    sensor of an impulse; impulse_deg: 1-σ size of an impulse (deg); yaw_bias_deg_s: 1-σ of the
    per-sensor yaw drift rate (deg/s) integrated over the sequence (§7.4.1 "random small bias");
    interference_prob: chance per sequence and sensor of one magnetic-interference event;
    interference_deg: peak yaw error of an event (deg, uniform up to this); interference_s:
    event duration (s).
    """

    noise_deg: float = 1.0
    impulse_prob: float = 0.002
    impulse_deg: float = 10.0
    yaw_bias_deg_s: float = 0.05
    interference_prob: float = 0.3
    interference_deg: float = 30.0
    interference_s: float = 4.0


def rotate_heading(motion: Motion, yaw_rad: float) -> Motion:
    """The motion turned by ``yaw_rad`` about the vertical (SMPL y) axis through the world origin."""
    q_yaw = rot.from_rotvec(yaw_rad * _UP_SMPL)
    rv = motion.joint_rotvec.copy()
    rv[:, 0] = rot.as_rotvec(rot.mul(q_yaw, rot.from_rotvec(rv[:, 0])))
    return Motion(
        motion.name,
        motion.rate_hz,
        rv,
        rot.rotate(q_yaw, motion.root_pos),
        motion.offsets,
        motion.source,
        motion.licence,
        {**motion.meta, "heading_rad": yaw_rad},
    )


def _yaw(angle_rad: np.ndarray) -> np.ndarray:
    """[...] rad → [..., 4] rotations about ENU up."""
    return rot.from_rotvec(np.asarray(angle_rad)[..., None] * _UP_ENU)


def white_and_impulse_noise(
    q_world_from_sensor: np.ndarray, params: SensorAugmentParams, rng: np.random.Generator
) -> np.ndarray:
    """[T, S, 4] → [T, S, 4] with small random rotations on the sensor side (noise of the filter's output)."""
    shape = q_world_from_sensor.shape[:-1]
    noise = rng.normal(scale=np.radians(params.noise_deg), size=(*shape, 3))
    hits = rng.random(shape) < params.impulse_prob
    noise[hits] += rng.normal(scale=np.radians(params.impulse_deg), size=(int(hits.sum()), 3))
    return rot.mul(q_world_from_sensor, rot.from_rotvec(noise))


def yaw_drift(q_world_from_sensor: np.ndarray, rate_hz: float, params: SensorAugmentParams, rng) -> np.ndarray:
    """Heading drift of §7.4.1: yaw(t) = b·t with b ~ N(0, yaw_bias_deg_s) per sensor. [T, S, 4] → [T, S, 4]."""
    T, S = q_world_from_sensor.shape[:2]
    bias = rng.normal(scale=np.radians(params.yaw_bias_deg_s), size=S)
    t = np.arange(T) / rate_hz
    return rot.mul(_yaw(t[:, None] * bias[None, :]), q_world_from_sensor)


def magnetic_interference(
    q_world_from_sensor: np.ndarray, rate_hz: float, params: SensorAugmentParams, rng
) -> tuple[np.ndarray, np.ndarray]:
    """Transient yaw errors of §7.6.9: a raised-cosine bump of random sign and size per event.

    Returns (q [T, S, 4], yaw_error [T, S] rad) so that a consumer can label disturbed frames.
    """
    T, S = q_world_from_sensor.shape[:2]
    yaw = np.zeros((T, S))
    n = max(2, int(params.interference_s * rate_hz))
    bump = 0.5 * (1 - np.cos(2 * np.pi * np.arange(n) / (n - 1)))
    for s in np.flatnonzero(rng.random(S) < params.interference_prob):
        start = int(rng.integers(0, max(1, T - n)))
        size = rng.uniform(-1, 1) * np.radians(params.interference_deg)
        stop = min(T, start + n)
        yaw[start:stop, s] += size * bump[: stop - start]
    return rot.mul(_yaw(yaw), q_world_from_sensor), yaw


def augment_sensor_orientations(
    q_world_from_sensor: np.ndarray, rate_hz: float, params: SensorAugmentParams, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """All sensor augmentations in order: drift, interference, noise. Returns (q [T, S, 4], yaw_error [T, S] rad)."""
    q = yaw_drift(q_world_from_sensor, rate_hz, params, rng)
    q, yaw = magnetic_interference(q, rate_hz, params, rng)
    return rot.normalize(white_and_impulse_noise(q, params, rng)), yaw
