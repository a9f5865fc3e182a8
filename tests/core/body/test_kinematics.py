import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_INDEX, MIRROR, PARENTS
from imocap.core.body.kinematics import forward_kinematics
from imocap.core.body.motion import R_ENU_FROM_SMPL
from imocap.core.body.sites import DEFAULT_SITES, sensor_poses
from imocap.core.body.skeleton import pelvis_height, rest_offsets


def test_parents_precede_children_and_mirror_is_an_involution():
    assert all(p < j for j, p in enumerate(PARENTS) if p >= 0)
    assert all(MIRROR[MIRROR[i]] == i for i in range(24))


def test_tpose_stature_matches_height():
    off = rest_offsets(1.80)
    _, pos = forward_kinematics(rot.identity((24,)), off, [0, pelvis_height(1.80), 0])
    # Head joint sits ~8 % of stature below the crown; ankles ~4 % above the floor (anthropometry).
    assert 0.88 * 1.80 < pos[JOINT_INDEX["head"], 1] < 0.95 * 1.80
    assert 0.02 < pos[JOINT_INDEX["left_ankle"], 1] < 0.10
    # Arm span of a T-pose is about the stature (Vitruvian ratio), hands to knuckles ~0.95 H.
    span = pos[JOINT_INDEX["left_hand"], 0] - pos[JOINT_INDEX["right_hand"], 0]
    assert 0.9 * 1.80 < span < 1.1 * 1.80


def test_bent_elbow_moves_wrist_by_forearm_length():
    off = rest_offsets()
    q = rot.identity((2, 24))
    q[1, JOINT_INDEX["left_elbow"]] = rot.from_rotvec([0, np.pi / 2, 0])
    _, pos = forward_kinematics(q, off)
    forearm = np.linalg.norm(off[JOINT_INDEX["left_wrist"]])
    moved = np.linalg.norm(pos[1, JOINT_INDEX["left_wrist"]] - pos[0, JOINT_INDEX["left_wrist"]])
    assert np.isclose(moved, np.sqrt(2) * forearm, atol=1e-12)


def test_sensor_sites_follow_their_segments():
    off = rest_offsets()
    q = rot.identity((24,))
    qw, pos = forward_kinematics(q, off)
    q_s, p_s = sensor_poses(qw, pos, off)
    assert q_s.shape == (len(DEFAULT_SITES), 4)
    wrist = p_s[0]
    elbow, hand = pos[JOINT_INDEX["left_elbow"]], pos[JOINT_INDEX["left_wrist"]]
    assert elbow[0] < wrist[0] < hand[0]


def test_enu_from_smpl_is_a_proper_rotation_facing_north():
    assert np.isclose(np.linalg.det(R_ENU_FROM_SMPL), 1.0)
    assert np.allclose(R_ENU_FROM_SMPL @ [0, 0, 1], [0, 1, 0])  # forward → north
    assert np.allclose(R_ENU_FROM_SMPL @ [0, 1, 0], [0, 0, 1])  # up → up
