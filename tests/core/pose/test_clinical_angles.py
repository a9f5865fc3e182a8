"""Clinical (ISB) angles of poses (imocap.core.pose.clinical) against the anatomy service's own joint angles."""

import numpy as np
import pytest

from imocap.core import rotations as rot
from imocap.core.anatomy import joint_angles as ja
from imocap.core.body.joints import JOINT_INDEX, JOINT_NAMES
from imocap.core.body.kinematics import forward_kinematics
from imocap.core.body.skeleton import rest_offsets
from imocap.core.pose.clinical import CLINICAL_JOINTS, pose_joint_angles, skeleton_description


def test_equal_to_joint_angles_of_the_posed_segments():
    rv = np.random.default_rng(1).normal(0, 0.4, (7, 24, 3))
    got = pose_joint_angles(rv)
    q_world, _ = forward_kinematics(rot.from_rotvec(rv), rest_offsets())
    want = ja.joint_angles(q_world, JOINT_NAMES, None, "ISB")
    for k, name in enumerate(got.joints):
        i = want.joints.index(name)
        assert np.abs(ja.ref.wrap(got.angles[:, k] - want.angles[:, i])).max() < 1e-9, name
    assert np.isnan(got.sigma).all()


def test_knee_flexion_is_the_first_angle_and_sigma_follows_the_knee_sigma():
    neutral = np.zeros((1, 24, 3))
    base = pose_joint_angles(neutral, joints=("left_knee",)).angles[0, 0]
    bent = neutral.copy()
    bent[0, JOINT_INDEX["left_knee"], 0] = np.radians(40)  # about SMPL x, the body's left-right axis
    a = pose_joint_angles(bent, joints=("left_knee",)).angles[0, 0] - base
    assert abs(np.degrees(a[0])) == pytest.approx(40, abs=0.5)
    assert np.degrees(np.abs(a[1:])).max() < 0.5
    sigma = np.zeros((1, 24, 3))
    sigma[0, JOINT_INDEX["left_knee"]] = np.radians(5)
    s = pose_joint_angles(bent, sigma, ("left_knee", "right_knee")).sigma[0]
    assert np.degrees(s[0]) == pytest.approx([5, 5, 5], abs=0.6)
    assert np.degrees(s[1]).max() < 1e-6  # the right knee's angles do not depend on the left knee


def test_unknown_joint_and_bad_shape_are_refused():
    with pytest.raises(ValueError, match="unknown joint 'elbow'"):
        pose_joint_angles(np.zeros((1, 24, 3)), joints=("elbow",))
    with pytest.raises(ValueError, match="expected \\[T, 24, 3\\]"):
        pose_joint_angles(np.zeros((24, 3)))
    assert set(CLINICAL_JOINTS) <= {d.name for d in ja.JOINTS}
    sk = skeleton_description()
    assert len(sk["names"]) == len(sk["parents"]) == len(sk["offsets"]) == 24
