"""Anatomical channels: every sign checked by forward kinematics, and the read-back inverse."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_INDEX as J
from imocap.core.body.kinematics import forward_kinematics
from imocap.core.motion import channels as C
from imocap.core.motion.subject import Subject

SUBJECT = Subject()
DEG = np.pi / 180


def fk(extra: dict):
    ch = dict(C.neutral_channels(SUBJECT))
    for k, v in extra.items():
        ch[k] = ch.get(k, 0.0) + v
    q = C.pose_from_channels(ch, 1)
    qw, pos = forward_kinematics(q, SUBJECT.offsets)
    return qw[0], pos[0], q


def direction(pos, a, b):
    d = pos[J[b]] - pos[J[a]]
    return d / np.linalg.norm(d)


@pytest.mark.parametrize("side,s", [("left", 1.0), ("right", -1.0)])
def test_leg_signs_follow_clinical_convention(side, s):
    """SMPL frame x left, y up, z forward: flexion moves the thigh forward, the shank backward, the toes up."""
    _, p, _ = fk({f"{side}_hip_flexion": 40 * DEG})
    assert direction(p, f"{side}_hip", f"{side}_knee")[2] > 0.6  # sin 40° ≈ 0.64 forward
    _, p, _ = fk({f"{side}_knee_flexion": 60 * DEG})
    assert direction(p, f"{side}_knee", f"{side}_ankle")[2] < -0.8  # shank 63° back (3° neutral flexion)
    _, p, _ = fk({f"{side}_ankle_dorsiflexion": 20 * DEG})
    assert direction(p, f"{side}_ankle", f"{side}_foot")[1] > -0.1  # foot from 21° down to ~level
    _, p, _ = fk({f"{side}_hip_abduction": 20 * DEG})
    assert s * direction(p, f"{side}_hip", f"{side}_knee")[0] > 0.3  # thigh out to its own side
    _, p, _ = fk({f"{side}_hip_rotation": 30 * DEG})
    assert -s * direction(p, f"{side}_ankle", f"{side}_foot")[0] > 0.4  # internal: toes toward the midline


@pytest.mark.parametrize("side,s", [("left", 1.0), ("right", -1.0)])
def test_arm_signs_follow_clinical_convention(side, s):
    _, p, _ = fk({})
    assert direction(p, f"{side}_shoulder", f"{side}_elbow")[1] < -0.99  # neutral arm hangs down
    _, p, _ = fk({f"{side}_shoulder_flexion": 90 * DEG})
    assert direction(p, f"{side}_shoulder", f"{side}_elbow")[2] > 0.99  # forward
    _, p, _ = fk({f"{side}_shoulder_abduction": 88 * DEG})
    assert s * direction(p, f"{side}_shoulder", f"{side}_elbow")[0] > 0.99  # sideways out
    _, p, _ = fk({f"{side}_elbow_flexion": 82 * DEG})
    assert direction(p, f"{side}_elbow", f"{side}_wrist")[2] > 0.99  # forearm forward (8° neutral + 82°)
    qw, _, _ = fk({})
    palm = rot.rotate(qw[J[f"{side}_wrist"]], [0.0, -1.0, 0.0])  # T-pose palms face down (−y)
    assert -s * palm[0] > 0.99  # I-pose: palm toward the thigh
    qw, _, _ = fk({f"{side}_forearm_pronation": 90 * DEG})
    palm = rot.rotate(qw[J[f"{side}_wrist"]], [0.0, -1.0, 0.0])
    assert palm[2] < -0.95  # pronation turns the palm backward


def test_trunk_and_head_signs():
    qw, _, _ = fk({"trunk_flexion": 30 * DEG})
    assert rot.rotate(qw[J["spine3"]], [0, 1, 0])[2] > 0.45  # forward (30° + 2° lean)
    qw, _, _ = fk({"trunk_lateral": 30 * DEG})
    assert rot.rotate(qw[J["spine3"]], [0, 1, 0])[0] > 0.45  # to the left
    qw, _, _ = fk({"head_rotation": 60 * DEG})
    assert rot.rotate(qw[J["head"]], [0, 0, 1])[0] > 0.85  # face turns left
    qw, _, _ = fk({"pelvis_tilt": 20 * DEG})
    assert rot.rotate(qw[J["pelvis"]], [0, 1, 0])[2] > 0.3  # anterior tilt
    _, p, _ = fk({"pelvis_obliquity": 10 * DEG})
    assert p[J["left_hip"], 1] > p[J["right_hip"], 1] + 0.02  # left side up


single_plane = st.sampled_from(
    [
        ("left_hip_flexion", -25, 120),
        ("right_knee_flexion", 0, 135),
        ("left_ankle_dorsiflexion", -45, 30),
        ("trunk_flexion", -25, 75),
        ("head_rotation", -75, 75),
        ("right_elbow_flexion", 0, 140),
        ("left_collar_elevation", -8, 35),
        ("right_wrist_flexion", -60, 70),
    ]
)


@settings(max_examples=60)
@given(single_plane, st.floats(0, 1))
def test_anatomical_angles_read_back_channels(spec, frac):
    """pose_from_channels then anatomical_angles returns the angle (plus the neutral offset) to 1e-9 rad."""
    name, lo, hi = spec
    value = (lo + frac * (hi - lo)) * DEG
    ch = {name: np.array([value])}
    back = C.anatomical_angles(C.pose_from_channels(ch, 1))
    assert np.isclose(back[name][0], value, atol=1e-9)


@settings(max_examples=60)
@given(st.floats(-25, 110), st.floats(-20, 40), st.floats(-40, 40))
def test_hip_three_angles_read_back(flex, abd, rotn):
    ch = {"right_hip_flexion": flex * DEG, "right_hip_abduction": abd * DEG, "right_hip_rotation": rotn * DEG}
    back = C.anatomical_angles(C.pose_from_channels(ch, 1))
    for k, v in ch.items():
        assert np.isclose(back[k][0], v, atol=1e-9)


def test_shoulder_elevation_reads_arm_angle_from_hanging():
    back = C.anatomical_angles(C.pose_from_channels({"left_shoulder_abduction": 150 * DEG}, 1))
    assert np.isclose(np.rad2deg(back["left_shoulder_elevation"][0]), 150, atol=1e-6)
    back = C.anatomical_angles(C.pose_from_channels({"left_shoulder_flexion": -40 * DEG}, 1))
    assert np.isclose(np.rad2deg(back["left_shoulder_extension"][0]), 40, atol=1e-6)


def test_range_violations_reports_excess_and_unknown_channel_is_refused():
    q = C.pose_from_channels({"left_knee_flexion": 160 * DEG}, 1)
    bad = C.range_violations(q)
    assert "left_knee_flexion" in bad and bad["left_knee_flexion"][1] > 159
    with pytest.raises(ValueError, match="known channels"):
        C.pose_from_channels({"knee_flex": 0.1}, 1)
