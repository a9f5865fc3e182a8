"""The motion registry: every name generates a valid, deterministic Motion with the advertised signature."""

from __future__ import annotations

import inspect

import numpy as np
import pytest
from motion_helpers import seconds_for

from imocap.core.body.motion import Motion
from imocap.core.motion import MOTIONS, describe, generate, make_subject, session
from imocap.core.motion.standing import neutral_stance

REQUIRED = [
    "walk",
    "arm_raise",
    "arm_abduction",
    "squat",
    "sit_to_stand",
    "lunge",
    "trunk_bend",
    "head_turn",
    "rest",
    "i_pose",
    "functional_calibration",
    "mixed",
]


def test_registry_has_the_required_motions_with_descriptions():
    for name in REQUIRED:
        assert name in MOTIONS
        assert len(MOTIONS[name].description) > 10
    sig = inspect.signature(generate)
    assert list(sig.parameters)[:5] == ["name", "seconds", "rate_hz", "seed", "height_m"]
    assert sig.parameters["rate_hz"].default == 60.0 and sig.parameters["seed"].default == 0


@pytest.mark.parametrize("name", list(MOTIONS))
def test_every_motion_has_requested_length_rate_and_body(name):
    seconds = seconds_for(name)
    m = generate(name, seconds, rate_hz=50.0, seed=3, height_m=1.62)
    assert isinstance(m, Motion)
    assert m.name == name and m.rate_hz == 50.0
    assert abs(m.n_frames - seconds * 50.0) <= 1  # whole frames
    assert np.all(np.isfinite(m.joint_rotvec)) and np.all(np.isfinite(m.root_pos))
    assert np.allclose(m.offsets, make_subject(3, 1.62).offsets)
    assert m.meta["seed"] == 3 and m.meta["subject"]["height_m"] == 1.62


@pytest.mark.parametrize("name", list(MOTIONS))
def test_every_motion_starts_and_ends_in_the_neutral_stance(name):
    """So any two can be joined: first and last frames within 0.5° of each joint and 5 mm of the pelvis height."""
    m = generate(name, seconds_for(name), seed=5)
    sub = make_subject(5)
    neutral = neutral_stance(sub)
    from imocap.core import rotations as rot

    q = m.joint_quats()
    for frame in (0, -1):
        # heading may differ (walks turn); compare everything but the root rotation
        assert np.rad2deg(rot.angle_between(q[frame, 1:], neutral["joint_q"][1:]).max()) < 0.5
        assert abs(m.root_pos[frame, 1] - neutral["root_pos"][1]) < 0.005


def test_same_seed_same_motion_other_seed_other_motion():
    a = generate("mixed", 30, seed=11)
    b = generate("mixed", 30, seed=11)
    c = generate("mixed", 30, seed=12)
    assert np.array_equal(a.joint_rotvec, b.joint_rotvec) and np.array_equal(a.root_pos, b.root_pos)
    assert not np.allclose(a.joint_rotvec, c.joint_rotvec)


def test_random_bodies_differ_by_seed_and_stay_adult():
    heights = [make_subject(s).height_m for s in range(200)]
    assert 1.5 <= min(heights) and max(heights) <= 1.95
    assert 0.05 < np.std(heights) < 0.12  # drawn N(1.72, 0.09), clipped


def test_errors_name_what_is_accepted():
    with pytest.raises(ValueError, match="known motions"):
        generate("moonwalk", 5)
    with pytest.raises(ValueError, match="accepted: .*speed_m_s"):
        generate("walk", 5, speedd=1.0)
    assert "speed_m_s" in describe("walk")


def test_session_joins_segments_and_records_their_frames():
    m = session([("i_pose", 2.0), ("walk", 8.0, {"speed_m_s": 1.0}), ("squat", 6.0)], rate_hz=60, seed=2)
    names = [s["name"] for s in m.meta["segments"]]
    assert names == ["i_pose", "walk", "squat"]
    assert m.meta["segments"][-1]["stop"] == m.n_frames == 16 * 60


@pytest.mark.parametrize("name", [n for n in MOTIONS if n != "functional_calibration"])
@pytest.mark.parametrize("seconds,rate", [(0.5, 30.0), (2.0, 100.0), (5.0, 240.0)])
def test_short_clips_at_any_rate_stay_valid(name, seconds, rate):
    """The simulator asks for short clips at its own rates: still in range, exact frame count."""
    from imocap.core.motion.channels import range_violations

    m = generate(name, seconds, rate_hz=rate, seed=7)
    assert m.n_frames == max(2, round(seconds * rate))
    assert range_violations(m.joint_quats()) == {}


def test_functional_calibration_too_short_says_how_long():
    with pytest.raises(ValueError, match="at least"):
        generate("functional_calibration", 5.0)
