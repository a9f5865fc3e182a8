"""Mirroring (sagittal plane) and retargeting (our segment lengths)."""

from __future__ import annotations

import numpy as np
from mocap_helpers import smooth_motion

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_INDEX, MIRROR, PARENTS
from imocap.core.body.kinematics import motion_kinematics
from imocap.core.body.motion import Motion
from imocap.core.body.skeleton import pelvis_height, rest_offsets
from imocap.core.mocap.load import load_motion
from imocap.core.mocap.mirror import mirror_motion
from imocap.core.mocap.retarget import leg_length, retarget


def test_mirroring_twice_is_the_identity():
    m = smooth_motion(T=50, amp_deg=120.0)
    mm = mirror_motion(mirror_motion(m))
    np.testing.assert_array_equal(mm.joint_rotvec, m.joint_rotvec)
    np.testing.assert_array_equal(mm.root_pos, m.root_pos)
    np.testing.assert_array_equal(mm.offsets, m.offsets)
    assert mm.name == m.name


def test_left_arm_raise_mirrors_into_a_right_arm_raise():
    T = 30
    rv = np.zeros((T, 24, 3))
    rv[:, JOINT_INDEX["left_shoulder"], 2] = np.linspace(0, np.pi / 2, T)  # +z turn lifts the +x arm up
    m = Motion("raise", 60.0, rv, np.tile([0.0, pelvis_height(), 0.0], (T, 1)), rest_offsets())
    _, p = motion_kinematics(mirror_motion(m))
    lw, rw, rs = JOINT_INDEX["left_wrist"], JOINT_INDEX["right_wrist"], JOINT_INDEX["right_shoulder"]
    # Final frame: the right wrist is straight above the right shoulder, the left arm still out.
    assert p[-1, rw, 1] - p[-1, rs, 1] > 0.9 * np.linalg.norm(p[0, rw] - p[0, rs])
    assert abs(p[-1, rw, 0] - p[-1, rs, 0]) < 1e-9
    np.testing.assert_allclose(p[-1, lw], p[0, lw], atol=1e-12)


def test_mirrored_kinematics_is_the_mirror_image_joint_for_joint():
    m = smooth_motion(T=40, amp_deg=90.0, seed=4)
    m.offsets[JOINT_INDEX["left_knee"]] *= 1.1  # asymmetric body: offsets must swap sides too
    q, p = motion_kinematics(m)
    qm, pm = motion_kinematics(mirror_motion(m))
    np.testing.assert_allclose(pm[:, list(MIRROR)], p * [-1, 1, 1], atol=1e-12)
    # Rotations: M R M with M = diag(-1, 1, 1).
    M = np.diag([-1.0, 1, 1])
    np.testing.assert_allclose(rot.to_matrix(qm[:, list(MIRROR)]), M @ rot.to_matrix(q) @ M, atol=1e-12)


def test_retargeting_keeps_joint_rotations_and_gives_our_segment_lengths():
    m = smooth_motion(T=60)
    m.offsets = m.offsets * 0.9  # a shorter source body
    r = retarget(m, height_m=1.85)
    np.testing.assert_array_equal(r.joint_rotvec, m.joint_rotvec)
    np.testing.assert_array_equal(r.offsets, rest_offsets(1.85))
    _, p = motion_kinematics(r)
    for j in range(1, 24):  # every segment has our length in every frame
        seg = np.linalg.norm(p[:, j] - p[:, PARENTS[j]], axis=-1)
        np.testing.assert_allclose(seg, np.linalg.norm(rest_offsets(1.85)[j]), atol=1e-12)
    # Root translation scales with the legs (1.85 / (0.9 · 1.75)).
    np.testing.assert_allclose(r.root_pos, m.root_pos * (1.85 / (0.9 * 1.75)), rtol=1e-12)
    assert leg_length(rest_offsets(1.85)) / leg_length(m.offsets) == np.float64(r.meta["retarget_scale"])


def test_retargeted_real_walk_keeps_its_feet_near_the_floor(mocap_root):
    # CMU 16_15 (subject 16, locomotion): with our 1.75 m body the lowest foot joint stays within a few cm of where
    # the source's own body had it, scaled by the leg ratio (floor contact survives retargeting).
    rel = mocap_root / "cmu_amc/16/16_15.amc.xz"
    src = load_motion(rel)
    ours = load_motion(rel, height_m=1.75)
    feet = [JOINT_INDEX["left_ankle"], JOINT_INDEX["right_ankle"]]
    y_src = motion_kinematics(src)[1][:, feet, 1].min(axis=1) * ours.meta["retarget_scale"]
    y_ours = motion_kinematics(ours)[1][:, feet, 1].min(axis=1)
    assert np.abs(np.median(y_ours) - np.median(y_src)) < 0.03
