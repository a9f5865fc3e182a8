"""Joint-limit look-up maps (thesis §6.5.1): round trip, containment, known-impossible and normal poses."""

from __future__ import annotations

import numpy as np
import pytest

from imocap.core import rotations as rot
from imocap.core import swing_twist
from imocap.core.body.joints import JOINT_INDEX, N_JOINTS
from imocap.core.limits.axes import TWIST_AXIS, swing_twist_of_poses
from imocap.core.limits.maps import DEFAULT_TOLERANCE_DEG, LimitMaps, build_maps
from imocap.core.motion import generate

KNEE = JOINT_INDEX["left_knee"]


@pytest.fixture(scope="module")
def shipped() -> LimitMaps:
    return LimitMaps.load()


@pytest.mark.parametrize("axis", ["x", "y", "z"])
def test_swing_twist_round_trip_on_each_joint_axis(axis):
    rng = np.random.default_rng(1)
    params = rng.uniform(-1, 1, (500, 3)) * np.array([2.0, 2.0, 3.0]) / np.sqrt(2)
    q = swing_twist.from_swing_twist(params, axis)
    np.testing.assert_allclose(swing_twist.to_swing_twist(q, axis), params, atol=1e-9)


def test_pose_parameters_use_each_joints_twist_axis():
    rv = np.zeros((1, N_JOINTS, 3))
    rv[0, KNEE] = [0.0, 0.4, 0.0]  # pure rotation about the shank (y): all twist
    rv[0, JOINT_INDEX["left_elbow"]] = [0.3, 0.0, 0.0]  # about the forearm (x): all twist
    p = swing_twist_of_poses(rv)[0]
    np.testing.assert_allclose(p[KNEE], [0.0, 0.0, 0.4], atol=1e-12)
    np.testing.assert_allclose(p[JOINT_INDEX["left_elbow"]], [0.0, 0.0, 0.3], atol=1e-12)
    assert TWIST_AXIS[JOINT_INDEX["left_ankle"]] == "z"


def test_tau_bounds_contain_every_training_sample():
    poses = np.concatenate([generate(n, 6.0, seed=4).joint_rotvec for n in ("walk", "squat", "arm_raise")])
    poses = poses + np.random.default_rng(0).normal(0, 0.05, poses.shape)
    maps = build_maps(poses)
    assert maps.valid_poses(poses).all()
    # a twist 3° outside the bounds of some sample's bin is rejected
    p = swing_twist_of_poses(poses[:50])[:, KNEE]
    hi = maps.tau_max_deg[maps.slot(KNEE)][tuple(np.floor(np.degrees(p[:, :2]) + 180).astype(int).T)]
    assert not maps.is_valid(KNEE, p[:, 0], p[:, 1], np.radians(hi + 3.0)).any()


def test_saved_maps_load_back_equal(tmp_path):
    maps = build_maps(generate("walk", 4.0, seed=2).joint_rotvec)
    maps.save(tmp_path / "m.npz")
    back = LimitMaps.load(tmp_path / "m.npz")
    assert back.joints == maps.joints and np.array_equal(back.occupied, maps.occupied)
    occ = maps.occupied
    assert np.array_equal(back.tau_min_deg[occ], maps.tau_min_deg[occ])
    assert np.array_equal(back.tau_max_deg[occ], maps.tau_max_deg[occ])


def test_shipped_maps_are_small_and_load():
    from imocap.core.limits.maps import DEFAULT_MAPS_PATH

    assert DEFAULT_MAPS_PATH.stat().st_size < 1_000_000
    with pytest.raises(FileNotFoundError, match="imocap limits build"):
        LimitMaps.load(DEFAULT_MAPS_PATH.with_name("missing.npz"))


@pytest.mark.parametrize("knee", ["left_knee", "right_knee"])
def test_knee_hyperextended_30_deg_is_invalid(shipped, knee):
    j = JOINT_INDEX[knee]
    flexed = shipped.is_valid(j, np.radians(30.0), 0.0, 0.0, DEFAULT_TOLERANCE_DEG)
    hyper = shipped.is_valid(j, np.radians(-30.0), 0.0, 0.0, DEFAULT_TOLERANCE_DEG)
    assert flexed and not hyper  # flexion is +x (the shank swings backward), hyperextension −x


def test_normal_gait_cycle_is_valid_throughout(shipped):
    walk = generate("walk", 8.0, seed=11, speed_m_s=1.2)  # procedural walks are also in the training split
    valid = shipped.valid_poses(walk.joint_rotvec, DEFAULT_TOLERANCE_DEG)
    assert valid.all(), f"invalid frames per joint: {dict(zip(shipped.joints, (~valid).sum(0), strict=True))}"


def test_rotations_are_quaternion_sign_free(shipped):
    q = rot.from_rotvec(np.array([[0.3, 0.2, -0.1]]))
    a = swing_twist.to_swing_twist(q, "y")
    b = swing_twist.to_swing_twist(-q, "y")
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_tolerance_widens_swing_and_twist_by_that_many_degrees():
    occupied = np.zeros((1, 360, 360), dtype=bool)
    occupied[0, 180, 180] = True  # s1, s2 ∈ [0°, 1°)
    lo = np.full(occupied.shape, -10, dtype=np.int16)
    hi = np.full(occupied.shape, 20, dtype=np.int16)
    maps = LimitMaps((KNEE,), occupied, lo, hi)
    deg = np.radians
    assert maps.is_valid(KNEE, deg(0.5), deg(0.5), deg(20.0))
    assert not maps.is_valid(KNEE, deg(0.5), deg(0.5), deg(23.0))
    assert not maps.is_valid(KNEE, deg(3.5), deg(0.5), 0.0)
    assert maps.is_valid(KNEE, deg(0.5), deg(0.5), deg(23.0), tolerance_deg=5.0)
    assert maps.is_valid(KNEE, deg(5.5), deg(-4.5), deg(-14.0), tolerance_deg=5.0)
    assert not maps.is_valid(KNEE, deg(6.5), deg(0.5), 0.0, tolerance_deg=5.0)
    assert not maps.is_valid(KNEE, deg(0.5), deg(0.5), deg(26.0), tolerance_deg=5.0)
