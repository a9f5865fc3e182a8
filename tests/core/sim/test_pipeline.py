"""synthesize_recording: sensors, rates, magnetometer NaN marking, truth on disk, clear errors."""

import numpy as np
import pytest
from sim_motions import lively, static_pose

from imocap.core import rotations as rot
from imocap.core.body.sites import DEFAULT_SITES, SENSOR_NAMES
from imocap.core.recording import Recording
from imocap.core.sim import SynthError, synthesize_recording, truth_motion
from imocap.core.sim.pipeline import mag_sample_mask


def test_default_sensors_are_the_six_sites():
    rec = synthesize_recording(static_pose(), 1.0, 100.0)
    assert rec.sensors == list(SENSOR_NAMES)
    assert rec.sensors == ["left_wrist", "right_wrist", "left_lower_leg", "right_lower_leg", "head", "pelvis"]
    assert rec.acc.shape == rec.gyr.shape == rec.mag.shape == (100, 6, 3)
    assert rec.q_world_from_sensor.shape == (100, 6, 4)


def test_magnetometer_at_half_rate_is_nan_marked():
    rec = synthesize_recording(lively(seconds=2.0), 2.0, 1000.0)  # ICM-20602 + MMC3416: mag at 500 Hz
    has = ~np.isnan(rec.mag[..., 0])
    assert np.array_equal(has[:, 0], np.arange(rec.n_samples) % 2 == 0)
    assert np.all(has == has[:, :1])  # all sensors together, all three axes together
    assert np.array_equal(np.isnan(rec.mag).any(-1), np.isnan(rec.mag).all(-1))
    assert not np.isnan(rec.acc).any() and not np.isnan(rec.gyr).any()
    assert rec.meta["mag_rate_hz"] == 500.0


@pytest.mark.parametrize(("rate", "mag_rate", "expected"), [(100, 100, 100), (1000, 100, 100), (60, 25, 25)])
def test_magnetometer_sample_count_follows_its_rate(rate, mag_rate, expected):
    mask = mag_sample_mask(rate, float(rate), float(mag_rate))  # one second
    assert mask.sum() == expected
    gaps = np.diff(np.flatnonzero(mask))
    assert gaps.max() - gaps.min() <= 1  # evenly spread


def test_magnetometer_faster_than_samples_is_refused():
    with pytest.raises(SynthError, match="exceeds the sample rate"):
        synthesize_recording(static_pose(), 1.0, 100.0, mag_rate_hz=200.0)


def test_recording_round_trips_through_npz_with_its_truth(tmp_path):
    rec = synthesize_recording(lively(seconds=2.0), 2.0, 100.0, seed=2, environment="indoor")
    back = Recording.load(rec.save(tmp_path / "rec.npz"))
    assert np.array_equal(back.mag, rec.mag, equal_nan=True)
    assert np.array_equal(back.q_world_from_sensor, rec.q_world_from_sensor)
    for key in (
        "truth_q_world_from_segment",
        "truth_pos_world",
        "truth_field_world",
        "truth_joint_rotvec",
        "truth_S_gyr",
        "truth_bias_acc",
        "truth_temp",
        "truth_t_true_ns",
    ):
        assert np.array_equal(back.extras[key], rec.extras[key]), key
    assert (
        back.meta["truth_calibration"]["sensors"]["head"]["acc"]["S"]
        == rec.meta["truth_calibration"]["sensors"]["head"]["acc"]["S"]
    )
    assert back.meta["environment"]["name"] == "indoor"


def test_segment_truth_and_mounting_give_the_sensor_orientation():
    tilt = rot.from_rotvec([0.0, 0.3, 0.2])  # a sensor strapped on crooked
    sites = tuple(s.mounted(q_segment_from_sensor=tilt) if s.name == "left_wrist" else s for s in DEFAULT_SITES)
    rec = synthesize_recording(lively(seconds=2.0), 2.0, 100.0, sites=sites, errors=False)
    s = rec.sensors.index("left_wrist")
    q_seg = rec.extras["truth_q_world_from_segment"][:, s]
    assert rot.angle_between(rot.mul(q_seg, tilt), rec.q_world_from_sensor[:, s]).max() < 1e-12


def test_truth_motion_rebuilds_the_body():
    m = lively(seconds=2.0)
    rec = synthesize_recording(m, 2.0, 60.0, errors=False)
    tm = truth_motion(rec)
    assert tm.n_frames == rec.n_samples
    same = rot.angle_between(rot.from_rotvec(tm.joint_rotvec), m.joint_quats()[: tm.n_frames])
    assert same.max() < 1e-6  # float32 storage


def test_heading_turns_the_whole_recording_about_up():
    a = synthesize_recording(lively(seconds=2.0), 2.0, 100.0, errors=False)
    b = synthesize_recording(lively(seconds=2.0), 2.0, 100.0, errors=False, heading_deg=90.0)
    q_h = rot.from_rotvec([0, 0, np.pi / 2])
    assert rot.angle_between(b.q_world_from_sensor, rot.mul(q_h, a.q_world_from_sensor)).max() < 1e-9
    assert np.abs(b.acc - a.acc).max() < 1e-9  # body-frame specific force does not depend on heading
    assert np.abs(b.extras["truth_pos_world"] - rot.rotate(q_h, a.extras["truth_pos_world"])).max() < 1e-9


def test_asking_for_more_seconds_than_the_motion_has_is_a_clear_error():
    with pytest.raises(SynthError, match="lasts .* s; ask for at most"):
        synthesize_recording(static_pose(seconds=2.0), 5.0, 100.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"part": "bno055"}, "unknown sensor part"),
        ({"environment": "moon"}, "unknown magnetic environment"),
        ({"height_m": 1.8}, "height_m applies to a named"),
        ({"acc_range_g": 3}, "not offered"),
    ],
)
def test_bad_parameters_are_clear_errors(kwargs, match):
    with pytest.raises(SynthError, match=match):
        synthesize_recording(static_pose(), 1.0, 100.0, **kwargs)


def test_unknown_motion_name_is_a_clear_error():
    with pytest.raises(SynthError, match="cannot load motion 'no_such_motion'"):
        synthesize_recording("no_such_motion", 1.0, 100.0)


def _procedural_registry():
    try:
        from imocap.core import motion as procedural
    except ImportError:
        return None
    return procedural if hasattr(procedural, "MOTIONS") else None


@pytest.mark.skipif(_procedural_registry() is None, reason="procedural motion registry not present yet")
def test_named_walk_synthesizes_with_plausible_signals():
    rec = synthesize_recording("walk", 4.0, 100.0, seed=0)
    assert rec.n_samples == 400
    assert rec.meta["motion"]["name"].startswith("walk")
    shank = rec.sensors.index("left_lower_leg")
    assert np.abs(rec.gyr[:, shank]).max() > 2.0  # a walking shank swings at several rad/s
    acc_norm = np.linalg.norm(rec.acc, axis=-1)
    assert 5.0 < np.median(acc_norm) < 15.0
