"""Per-joint implausible bits for the pose message, without a bus."""

from __future__ import annotations

import numpy as np

from imocap.bus.codec import Pose, decode_pose, encode_pose
from imocap.core.body.joints import JOINT_INDEX, N_JOINTS
from imocap.core.limits.flag import LIMIT_VIOLATION, implausible_joints, limit_flags
from imocap.core.motion import generate
from imocap.core.pose.online import PoseFlag


def test_a_hyperextended_knee_sets_its_bit_and_the_flag():
    poses = generate("walk", 2.0, seed=3).joint_rotvec[:10].copy()
    knee = JOINT_INDEX["right_knee"]
    poses[5, knee] = [np.radians(-30.0), 0.0, 0.0]
    bits = implausible_joints(poses)
    assert bits.dtype == np.uint32 and bits[5] == 1 << knee
    assert (np.delete(bits, 5) == 0).all()
    flags = limit_flags(bits)
    assert flags[5] == PoseFlag.LIMIT_VIOLATION == LIMIT_VIOLATION and (np.delete(flags, 5) == 0).all()


def test_joints_the_model_does_not_predict_are_not_flagged():
    poses = np.zeros((1, N_JOINTS, 3))
    poses[0, JOINT_INDEX["left_wrist"]] = [0.0, 0.0, 3.0]  # far outside any wrist data, but not predicted
    assert implausible_joints(poses)[0] == 0


def test_the_bits_survive_the_pose_message():
    msg = Pose(subject="s", t_ns=1, joint_rotvec=np.zeros((N_JOINTS, 3)), flags=4, implausible_joints=1 << 5)
    back = decode_pose(encode_pose(msg))
    assert back.implausible_joints == 1 << 5 and back.flags == 4
    assert (
        decode_pose(encode_pose(Pose(subject="s", t_ns=1, joint_rotvec=np.zeros((N_JOINTS, 3))))).implausible_joints
        == 0
    )
