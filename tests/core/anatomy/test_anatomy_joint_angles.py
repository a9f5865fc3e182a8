"""Joint angles between adjacent segments: zero in the anatomical neutral posture, the clinical channels
read back with documented signs (docs/conventions.md), none for the six default sensors."""

from __future__ import annotations

import numpy as np
import pytest

from imocap.core import rotations as rot
from imocap.core.anatomy import reference as ref
from imocap.core.anatomy.joint_angles import joint_angles
from imocap.core.body.joints import JOINT_INDEX
from imocap.core.body.kinematics import forward_kinematics, motion_kinematics
from imocap.core.body.sites import DEFAULT_SITES
from imocap.core.motion import channels as C
from imocap.core.motion import generate
from imocap.core.motion.standing import merged

#: An Xsens-style 17-segment suit.
XSENS17 = (
    "pelvis", "spine3", "head", "left_collar", "right_collar", "left_shoulder", "right_shoulder", "left_elbow",
    "right_elbow", "left_wrist", "right_wrist", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle",
    "right_ankle",
)  # fmt: skip


def _segments_of(channels_deg: dict, T: int = 1, segs=XSENS17, heading=0.0):
    S = ref.ANATOMICAL_NEUTRAL
    ch = {k: np.deg2rad(np.asarray(v, dtype=float)) for k, v in channels_deg.items()}
    q = C.pose_from_channels(merged(S, ch), T)
    qw, _ = forward_kinematics(q, S.offsets)
    qw = rot.mul(ref.world_from_body(heading), qw)  # into ENU, facing some heading
    return qw[:, [JOINT_INDEX[s] for s in segs]]


def test_the_six_default_sensors_have_no_adjacent_segments():
    segs = [s.segment for s in DEFAULT_SITES]
    b = joint_angles(_segments_of({}, segs=segs), segs, np.zeros((1, 6)))
    assert b.joints == () and b.angles.shape == (1, 0, 3) and b.sigma.shape == (1, 0, 3)


@pytest.mark.parametrize("convention", ["ISB", "XYZ"])
def test_every_angle_is_zero_in_the_anatomical_neutral_posture(convention):
    b = joint_angles(_segments_of({}, heading=1.1), XSENS17, convention=convention)
    assert len(b.joints) == 16
    assert np.abs(b.angles).max() < 1e-9


@pytest.mark.parametrize(
    "channel, joint, isb, xyz",
    [
        ("left_hip_flexion", "left_hip", (30, 0, 0), (-30, 0, 0)),
        ("right_hip_abduction", "right_hip", (0, -30, 0), (0, 0, -30)),
        ("left_hip_abduction", "left_hip", (0, 30, 0), (0, 0, 30)),
        ("left_knee_flexion", "left_knee", (-30, 0, 0), (30, 0, 0)),
        ("right_ankle_dorsiflexion", "right_ankle", (30, 0, 0), (-30, 0, 0)),
        ("left_elbow_flexion", "left_elbow", (30, 0, 0), (-30, 0, 0)),
        ("right_forearm_pronation", "right_elbow", (0, 0, 30), (0, 30, 0)),
        ("left_shoulder_abduction", "left_shoulder", (0, 30, 0), (0, 0, 30)),
        ("left_shoulder_flexion", "left_shoulder", (-90, 30, 90), (-30, 0, 0)),
        ("trunk_rotation", "trunk", (0, 0, 30), (0, 30, 0)),
    ],
)
def test_clinical_channels_read_back_with_the_documented_signs(channel, joint, isb, xyz):
    q = _segments_of({channel: 30.0}, heading=-0.7)
    for conv, want in (("ISB", isb), ("XYZ", xyz)):
        b = joint_angles(q, XSENS17, convention=conv)
        got = np.rad2deg(b.angles[0, b.joints.index(joint)])
        assert np.allclose(got, want, atol=0.05), (conv, got)
        others = np.delete(b.angles[0], b.joints.index(joint), axis=0)
        assert np.abs(others).max() < 1e-6  # nothing else moved


def test_a_walk_on_17_segments_gives_the_knee_flexion_of_the_body_model():
    m = generate("walk", 3.0, rate_hz=30.0, seed=0)
    qw, _ = motion_kinematics(m)
    q = qw[:, [JOINT_INDEX[s] for s in XSENS17]]
    b = joint_angles(q, XSENS17, np.full(q.shape[:2], 0.01), convention="XYZ")
    k = b.joints.index("left_knee")
    # the model's knee is a hinge about x: the XYZ angle is the knee rotation itself
    knee = rot.as_rotvec(m.joint_quats()[:, JOINT_INDEX["left_knee"]])[:, 0]
    assert np.allclose(b.angles[:, k, 0], knee, atol=1e-6)
    assert np.rad2deg(np.ptp(b.angles[:, k, 0])) > 40  # a real gait knee swing
    # σ: independent segment errors add, √2·0.01, times the Euler Jacobian (≥ 1)
    assert np.all(b.sigma[:, k] >= np.sqrt(2) * 0.01 - 1e-9) and np.all(b.sigma[:, k] < 0.03)
