import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.kinematics import motion_kinematics
from imocap.core.body.motion import Motion
from imocap.core.body.skeleton import pelvis_height, rest_offsets
from imocap.core.dataset.augment import (
    SensorAugmentParams,
    augment_sensor_orientations,
    magnetic_interference,
    rotate_heading,
    white_and_impulse_noise,
    yaw_drift,
)


def _random_q(rng, T=600, S=6):
    return rot.normalize(rng.normal(size=(T, S, 4)))


def _inclination_deg(q_a, q_b):
    """Angle between the world-up axes seen by two orientations (0 when they differ by yaw only)."""
    up_a = rot.rotate(rot.conj(q_a), [0, 0, 1.0])
    up_b = rot.rotate(rot.conj(q_b), [0, 0, 1.0])
    return np.degrees(np.arccos(np.clip(np.sum(up_a * up_b, -1), -1, 1)))


def test_heading_rotation_turns_every_joint_about_vertical():
    rng = np.random.default_rng(1)
    rv = rng.normal(scale=0.3, size=(20, 24, 3))
    m = Motion("x", 60.0, rv, np.tile([0.3, pelvis_height(), 0.2], (20, 1)), rest_offsets())
    _, p0 = motion_kinematics(m)
    _, p1 = motion_kinematics(rotate_heading(m, 0.7))
    q = rot.from_rotvec([0, 0.7, 0])
    assert np.allclose(p1, rot.rotate(q, p0), atol=1e-9)


def test_yaw_drift_grows_linearly_and_keeps_inclination():
    rng = np.random.default_rng(2)
    q = _random_q(rng)
    p = SensorAugmentParams(yaw_bias_deg_s=1.0)
    q2 = yaw_drift(q, 60.0, p, np.random.default_rng(3))
    err = np.degrees(rot.angle_between(q2, q))  # [T, S]
    assert np.allclose(_inclination_deg(q2, q), 0, atol=1e-5)
    # angle(t) = |b| t: the ratio of the last to the middle frame is 2 for every sensor.
    assert np.allclose(err[-1] / err[299], 599 / 299, rtol=1e-6)


def test_interference_is_zero_outside_its_event():
    rng = np.random.default_rng(4)
    q = _random_q(rng)
    p = SensorAugmentParams(interference_prob=1.0, interference_s=2.0, interference_deg=40)
    q2, yaw = magnetic_interference(q, 60.0, p, np.random.default_rng(5))
    active = np.abs(yaw) > 0
    assert np.all(active.sum(0) <= 120)
    assert np.allclose(rot.angle_between(q2, q)[~active], 0, atol=1e-7)
    assert np.all(np.degrees(np.abs(yaw)).max(0) <= 40)


def test_white_noise_has_the_requested_size():
    q = rot.identity((20000, 1))
    p = SensorAugmentParams(noise_deg=2.0, impulse_prob=0.0)
    q2 = white_and_impulse_noise(q, p, np.random.default_rng(6))
    rv = np.degrees(rot.as_rotvec(q2)).reshape(-1, 3)
    assert np.allclose(rv.std(0), 2.0, rtol=0.05)  # 20000 samples: std error ≈ 0.5 %


def test_augmentation_is_deterministic_by_seed():
    q = _random_q(np.random.default_rng(7))
    a, _ = augment_sensor_orientations(q, 60.0, SensorAugmentParams(), np.random.default_rng(8))
    b, _ = augment_sensor_orientations(q, 60.0, SensorAugmentParams(), np.random.default_rng(8))
    assert np.array_equal(a, b)
