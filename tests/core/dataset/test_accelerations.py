"""Synthetic sensor accelerations (DIP-style baseline): known motions give known accelerations."""

import numpy as np
import pytest

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_INDEX
from imocap.core.body.kinematics import forward_kinematics
from imocap.core.body.motion import R_ENU_FROM_SMPL
from imocap.core.body.sites import DEFAULT_SITES, SENSOR_NAMES, sensor_poses
from imocap.core.body.skeleton import rest_offsets
from imocap.core.dataset.accelerations import (
    AccelNoiseParams,
    augment_accelerations,
    second_difference,
    sensor_accelerations,
)

RATE = 60.0


def test_second_difference_of_a_parabola_is_its_constant_everywhere():
    t = np.arange(50) / RATE
    p = np.stack([0.5 * 3.0 * t**2, -2.0 * t**2 + t, np.ones_like(t)], -1)  # a = (3, -4, 0)
    a = second_difference(p, RATE)
    assert np.allclose(a, [3.0, -4.0, 0.0], atol=1e-9)
    assert np.all(second_difference(p[:2], RATE) == 0.0)  # too short: zeros
    assert np.allclose(second_difference(p[:5], RATE), [3.0, -4.0, 0.0], atol=1e-9)  # n shrinks to 2


def test_a_body_turning_at_constant_rate_gives_the_centripetal_acceleration():
    """The whole body spins about the vertical through the root at ω: every site accelerates by
    ω² r toward the axis (r its horizontal distance), relative to the root joint on the axis."""
    omega, T = 2.0, 120
    jr = np.zeros((T, 24, 3))
    jr[:, 0, 1] = omega * np.arange(T) / RATE  # SMPL y is up
    acc = sensor_accelerations(jr, RATE)  # [T, 6, 3] ENU
    q_w, pos = forward_kinematics(rot.from_rotvec(jr), rest_offsets())
    _, p = sensor_poses(q_w, pos, rest_offsets(), DEFAULT_SITES)
    p_enu = p @ R_ENU_FROM_SMPL.T
    radial = p_enu.copy()
    radial[..., 2] = 0.0  # from the vertical axis through the root joint
    n = 4  # the smoothing second difference of a circle is exact with this factor
    factor = (2.0 - 2.0 * np.cos(n * omega / RATE)) / (n / RATE) ** 2
    inner = slice(n, T - n)  # the first and last n frames repeat their nearest inner neighbour
    assert np.allclose(acc[inner], -factor * radial[inner], atol=1e-9)
    assert np.allclose(acc[inner], -(omega**2) * radial[inner], rtol=2e-3, atol=1e-6)  # ≈ centripetal ω² r
    assert np.array_equal(acc[0], acc[n]) and np.array_equal(acc[-1], acc[-n - 1])
    assert np.all(np.linalg.norm(radial[:, SENSOR_NAMES.index("left_wrist")], axis=-1) > 0.1)  # not trivial


def test_a_bending_elbow_accelerates_only_the_wrist_sensor():
    T = 60
    jr = np.zeros((T, 24, 3))
    jr[:, JOINT_INDEX["left_elbow"], 1] = 0.5 * (np.arange(T) / RATE) ** 2  # accelerating flexion
    acc = sensor_accelerations(jr, RATE)
    moving = np.linalg.norm(acc, axis=-1).max(0)
    assert moving[SENSOR_NAMES.index("left_wrist")] > 0.05
    assert np.all(np.delete(moving, SENSOR_NAMES.index("left_wrist")) < 1e-12)


def test_augmentation_rotates_by_each_sensors_orientation_error_and_adds_noise():
    rng = np.random.default_rng(0)
    acc = rng.standard_normal((200, 6, 3))
    q = rot.normalize(rng.standard_normal((200, 6, 4)))
    none = AccelNoiseParams(noise_ms2=0.0, bias_ms2=0.0)
    assert np.allclose(augment_accelerations(acc, q, q, rng, none), acc)
    yaw = rot.from_rotvec(np.array([0.0, 0.0, 0.3]))
    q_est = rot.mul(yaw, q)  # a 0.3 rad yaw error of every sensor
    assert np.allclose(augment_accelerations(acc, q, q_est, rng, none), rot.rotate(yaw, acc))
    noisy = augment_accelerations(acc, q, q, np.random.default_rng(1), AccelNoiseParams(0.2, 0.0))
    assert np.std(noisy - acc) == pytest.approx(0.2, rel=0.1)


def test_bad_joint_array_is_a_clear_error():
    with pytest.raises(ValueError, match=r"\[T, 24, 3\]"):
        sensor_accelerations(np.zeros((10, 22, 3)))
