"""The I-pose (thesis §5.5) and the functional calibration movements (§5.5.1)."""

from __future__ import annotations

import numpy as np
from motion_helpers import joint_speed_deg_s

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_INDEX as J
from imocap.core.body.kinematics import motion_kinematics
from imocap.core.motion import generate, make_subject


def test_i_pose_is_static_with_arms_down_by_the_thighs():
    for seed in range(5):
        m = generate("i_pose", 3.0, seed=seed)
        h = make_subject(seed).height_m
        assert np.array_equal(m.joint_rotvec, np.broadcast_to(m.joint_rotvec[0], m.joint_rotvec.shape))
        assert np.array_equal(m.root_pos, np.broadcast_to(m.root_pos[0], m.root_pos.shape))
        qw, p = motion_kinematics(m.slice(0, 1))
        for side, s in (("left", 1.0), ("right", -1.0)):
            hand, shoulder = p[0, J[f"{side}_hand"]], p[0, J[f"{side}_shoulder"]]
            hip, knee = p[0, J[f"{side}_hip"]], p[0, J[f"{side}_knee"]]
            assert hand[1] < shoulder[1] - 0.3 * h  # hands well below the shoulders (arm ≈ 0.39 H)
            assert knee[1] < hand[1] < hip[1] + 0.05 * h  # at thigh height
            assert 0.0 < s * (hand[0] - hip[0]) < 0.12 * h  # beside the thigh, outside it
            assert abs(hand[2] - hip[2]) < 0.06 * h  # not in front or behind
            palm = rot.rotate(qw[0, J[f"{side}_wrist"]], [0.0, -1.0, 0.0])
            assert -s * palm[0] > 0.9  # palm faces the thigh
        head_up = rot.rotate(qw[0, J["head"]], [0.0, 1.0, 0.0])
        assert head_up[1] > np.cos(np.deg2rad(3))  # head level


def test_functional_calibration_follows_the_thesis_sequence():
    m = generate("functional_calibration", 40.0, seed=3)
    names = [s["name"] for s in m.meta["segments"]]
    assert names == [
        "i_pose",
        "leg_swing_left",
        "leg_swing_right",
        "arm_swing_left",
        "arm_swing_right",
        "trunk_flexion",
        "i_pose",
    ]
    for seg in m.meta["segments"]:
        if seg["name"] == "i_pose":
            w = joint_speed_deg_s(m.slice(seg["start"], seg["stop"]))
            assert w.max() < 1e-6  # static


def _axis_spread_deg(q_world: np.ndarray, rate: float) -> float:
    """Angle (deg, 90th percentile) between the segment's world angular velocity and its mean axis, while moving."""
    w = rot.as_rotvec(rot.mul(q_world[1:], rot.conj(q_world[:-1]))) * rate  # world-frame rate
    speed = np.linalg.norm(w, axis=-1)
    moving = speed > 0.3 * speed.max()
    u = w[moving] / speed[moving, None]
    axis = np.linalg.svd(u, full_matrices=False)[2][0]
    return float(np.percentile(np.rad2deg(np.arccos(np.clip(np.abs(u @ axis), 0, 1))), 90))


def test_functional_limb_rotations_stay_in_one_plane():
    """§5.5.1: each limb rotates about a fixed axis (the gyro average defines it): axis spread below 10°,
    and that axis is the body's left-right axis (x) within 10°."""
    m = generate("functional_calibration", 40.0, seed=3)
    qw, _ = motion_kinematics(m)
    for seg in m.meta["segments"]:
        part = {"leg_swing_left": "left_hip", "leg_swing_right": "right_hip"}.get(seg["name"])
        part = part or {"arm_swing_left": "left_shoulder", "arm_swing_right": "right_shoulder"}.get(seg["name"])
        if part is None:
            continue
        q = qw[seg["start"] : seg["stop"], J[part]]
        assert _axis_spread_deg(q, m.rate_hz) < 10.0
        w = rot.as_rotvec(rot.mul(q[1:], rot.conj(q[:-1])))
        axis = np.linalg.svd(w, full_matrices=False)[2][0]
        assert abs(axis[0]) > np.cos(np.deg2rad(10.0))
