"""Profiles, leg IK and ground contact: the pieces every procedural motion is built from."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_INDEX as J
from imocap.core.body.kinematics import forward_kinematics
from imocap.core.motion import channels as C
from imocap.core.motion.ground import contact_positions
from imocap.core.motion.leg_ik import solve_leg
from imocap.core.motion.profiles import keyframes, min_jerk, repetition_profile
from imocap.core.motion.standing import neutral_stance
from imocap.core.motion.subject import Subject


def test_min_jerk_starts_and_stops_at_rest():
    x = np.linspace(0, 1, 10001)
    s = min_jerk(x)
    v = np.gradient(s, x)
    assert s[0] == 0 and s[-1] == 1
    assert abs(v[0]) < 1e-3 and abs(v[-1]) < 1e-3
    assert np.isclose(v.max(), 15 / 8, atol=1e-3)  # analytic peak velocity


def test_keyframes_hold_and_pass_through_keys():
    t = np.linspace(-1, 5, 601)
    y = keyframes(t, [0, 1, 3], [0.0, 2.0, -1.0])
    assert np.allclose(y[t <= 0], 0) and np.allclose(y[t >= 3], -1)
    assert np.isclose(keyframes(np.array([1.0]), [0, 1, 3], [0.0, 2.0, -1.0])[0], 2.0)
    # No kinks: second differences stay at the smooth curve's peak acceleration (10/√3 · 2 per s²) · dt².
    assert np.max(np.abs(np.diff(y, 2))) < 1.05 * (10 / np.sqrt(3)) * 2 * 0.01**2


@settings(max_examples=30, deadline=None)
@given(st.floats(3, 30), st.floats(1, 5), st.integers(0, 10_000))
def test_repetitions_stay_in_unit_range_and_switch_only_at_rest(seconds, period, seed):
    t = np.arange(int(seconds * 60)) / 60
    prof, idx = repetition_profile(t, seconds, period, np.random.default_rng(seed), return_index=True)
    assert prof.min() >= -1e-12 and prof.max() <= 1 + 1e-12  # round-off only (hypothesis found -4.4e-16)
    assert abs(prof[0]) < 1e-12 and abs(prof[-1]) < 1e-9
    switch = np.nonzero(np.diff(idx))[0]
    assert np.all(prof[switch] < 1e-9) and np.all(prof[switch + 1] < 1e-9)


def test_leg_ik_puts_ankle_and_foot_where_asked():
    """Targets within reach: FK of the solved leg reproduces ankle position (1e-9 m) and foot orientation."""
    sub = Subject()
    rng = np.random.default_rng(0)
    n = 50
    stance = neutral_stance(sub)
    q = np.broadcast_to(stance["joint_q"], (n, 24, 4)).copy()
    q[:, 0] = rot.from_rotvec(rng.normal(scale=0.1, size=(n, 3)))
    root = stance["root_pos"] + rng.normal(scale=[0.03, 0.0, 0.03], size=(n, 3)) - [0, 0.1, 0]
    ankle = stance["pos"][J["left_ankle"]] + rng.normal(scale=0.03, size=(n, 3))
    q_foot = rot.from_rotvec(rng.normal(scale=0.2, size=(n, 3)))
    qh, qk, qa, miss = solve_leg(q[:, 0], root, ankle, q_foot, sub.offsets, "left")
    assert miss.max() == 0
    q[:, J["left_hip"]], q[:, J["left_knee"]], q[:, J["left_ankle"]] = qh, qk, qa
    qw, pos = forward_kinematics(q, sub.offsets, root)
    assert np.abs(pos[:, J["left_ankle"]] - ankle).max() < 1e-9
    assert rot.angle_between(qw[:, J["left_ankle"]], q_foot).max() < 1e-9
    knee = C.anatomical_angles(q)["left_knee_flexion"]
    assert knee.min() >= np.deg2rad(0.5) - 1e-9  # a hinge that never hyperextends


def test_neutral_stance_stands_on_the_floor():
    """All six foot contact points touch y = 0 (1 mm) in the neutral stance, for short and tall bodies."""
    for h in (1.5, 1.75, 1.95):
        sub = Subject(height_m=h)
        st_ = neutral_stance(sub)
        P = contact_positions(st_["q_world"][None], st_["pos"][None], sub.offsets, sub.pelvis_height_m)
        assert np.abs(P[..., 1]).max() < 1e-3
