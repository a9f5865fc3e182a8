"""Sensor-to-segment calibration: what one I-pose and the functional movements can recover (thesis §5.5.1, §7.4.4)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from anatomy_helpers import functional_recording, mounted_sites, random_rotations, window  # noqa: E402

from imocap.core import rotations as rot  # noqa: E402
from imocap.core.anatomy import reference as ref  # noqa: E402
from imocap.core.anatomy.calibration import (  # noqa: E402
    AnatomyCalibration,
    CalibrationRejected,
    calibrate_functional,
    calibrate_static,
)
from imocap.core.sim.pipeline import synthesize_recording  # noqa: E402

PELVIS = 5  # index of the pelvis sensor in DEFAULT_SITES


def _i_pose(seed):
    m, rec, mounts, subj = functional_recording(seed)
    a, b = window(m, "i_pose")
    return rec, mounts, subj, a, b


@pytest.mark.parametrize("seed", [0, 3])
def test_static_recovers_mountings_within_1deg_when_the_pelvis_strap_is_not_turned_about_vertical(seed):
    # One static pose cannot tell the pelvis strap's turn about vertical from the subject's heading;
    # with the pelvis strap tilted only, every other sensor's full 3-D mounting is recovered.
    m, rec0, mounts, subj = functional_recording(seed)
    q_ref = ref.i_pose_reference(["pelvis"], subj)[0]
    v = rot.rotate(rot.conj(q_ref), ref.UP_SMPL)  # pelvis vertical in its own frame
    axis = np.cross(v, [0.3, 0.1, 1.0])
    axis /= np.linalg.norm(axis)
    mounts = mounts.copy()
    mounts[PELVIS] = rot.from_rotvec(axis * np.deg2rad(25.0))
    sites = mounted_sites(mounts)
    rec = synthesize_recording(m, None, 30.0, errors=False, joint_truth=False, sites=sites, heading_deg=-70)
    a, b = window(m, "i_pose")
    q, t = rec.q_world_from_sensor[a:b], rec.t_ns[a:b]
    cal = calibrate_static(q, rec.sensors, t_ns=t, acc=rec.acc[a:b], subject=subj)
    err = np.rad2deg(rot.angle_between(cal.q_segment_from_sensor, mounts))
    assert err.max() < 1.0, err
    assert abs(cal.quality["heading_deg"] - (-70.0)) < 1.0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_static_mounting_errors_are_one_rotation_about_vertical_shared_by_all_sensors(seed):
    rec, mounts, subj, a, b = _i_pose(seed)
    cal = calibrate_static(rec.q_world_from_sensor[a:b], rec.sensors, t_ns=rec.t_ns[a:b], subject=subj)
    q_ref = cal.q_reference_segment
    v = rot.rotate(rot.conj(q_ref), ref.UP_SMPL)  # [S, 3] each segment's I-pose vertical
    E = rot.mul(cal.q_segment_from_sensor, rot.conj(mounts))  # error, in the segment frame
    tilt = np.rad2deg(np.arccos(np.clip(np.sum(rot.rotate(E, v) * v, -1), -1, 1)))
    assert tilt.max() < 0.1, tilt  # the vertical is observed exactly
    twist = np.rad2deg(ref.wrap(2 * np.arctan2(np.sum(E[:, 1:] * v, -1), E[:, 0])))
    assert np.ptp(twist) < 0.2, twist  # one common heading error (the pelvis strap's turn)
    # and the I-pose itself is reproduced exactly
    seg = cal.apply(rec.q_world_from_sensor[a:b])
    truth = rec.extras["truth_q_world_from_segment"][a:b]
    rel = rot.mul(rot.conj(seg[:, PELVIS : PELVIS + 1]), seg)
    rel_t = rot.mul(rot.conj(truth[:, PELVIS : PELVIS + 1]), truth)
    assert np.rad2deg(rot.angle_between(rel, rel_t)).max() < 0.1


@pytest.mark.parametrize("seed", [0, 1, 4])
def test_functional_recovers_mountings_and_earth_heading_offsets_within_1deg(seed):
    m, rec, mounts, subj = functional_recording(seed)
    rng = np.random.default_rng(100 + seed)
    delta = np.deg2rad(rng.uniform(-5, 5, 6))
    delta[PELVIS] = 0.0  # the world is the pelvis sensor's earth frame
    off = ref.heading_rotation(delta)
    q_seen = rot.mul(rot.conj(off)[None], rec.q_world_from_sensor)  # each sensor's own earth frame
    cal = calibrate_functional(q_seen, rec.sensors, m.meta["segments"], t_ns=rec.t_ns, subject=subj)
    assert np.rad2deg(rot.angle_between(cal.q_segment_from_sensor, mounts)).max() < 1.0
    assert np.rad2deg(rot.angle_between(cal.q_world_from_earth, off)).max() < 1.0
    seg = cal.apply(q_seen)
    assert np.rad2deg(rot.angle_between(seg, rec.extras["truth_q_world_from_segment"])).max() < 1.5


def test_functional_with_the_gyroscope_gives_the_same_mountings_as_with_orientations():
    m, rec, mounts, subj = functional_recording(1)
    a = calibrate_functional(rec.q_world_from_sensor, rec.sensors, m.meta["segments"], t_ns=rec.t_ns, subject=subj)
    b = calibrate_functional(
        rec.q_world_from_sensor, rec.sensors, m.meta["segments"], t_ns=rec.t_ns, subject=subj, gyr=rec.gyr
    )
    assert np.rad2deg(rot.angle_between(a.q_segment_from_sensor, b.q_segment_from_sensor)).max() < 0.3


def test_a_leg_moving_during_the_i_pose_is_rejected_with_a_sentence():
    rec, mounts, subj, a, b = _i_pose(0)
    q = rec.q_world_from_sensor[a:b].copy()
    k = rec.sensors.index("left_lower_leg")
    turn = np.linspace(0, np.deg2rad(4.2), b - a)
    q[:, k] = rot.mul(rot.from_rotvec(turn[:, None] * np.array([1.0, 0, 0])), q[:, k])
    with pytest.raises(CalibrationRejected) as e:
        calibrate_static(q, rec.sensors, t_ns=rec.t_ns[a:b], subject=subj)
    msg = str(e.value)
    assert msg.startswith("the left_lower_leg sensor moved during the I-pose (4.2° in 2.0 s)"), msg
    assert msg.endswith("stand still and repeat")


def test_short_nan_and_missing_sensors_are_rejected_with_what_to_do():
    rec, mounts, subj, a, b = _i_pose(0)
    q, t = rec.q_world_from_sensor[a:b], rec.t_ns[a:b]
    with pytest.raises(CalibrationRejected, match=r"lasted 0\.5 s; hold it still for at least 1 s"):
        calibrate_static(q[:15], rec.sensors, t_ns=t[:15])
    bad = q.copy()
    bad[3:5, 0] = np.nan
    with pytest.raises(CalibrationRejected, match="the left_wrist sensor gave no orientation for 2 of 60 samples"):
        calibrate_static(bad, rec.sensors, t_ns=t)
    with pytest.raises(CalibrationRejected, match="no data from the head sensor"):
        calibrate_static(np.delete(q, 4, axis=1), [s for s in rec.sensors if s != "head"], t_ns=t)
    with pytest.raises(ValueError, match="unknown sensor"):
        calibrate_static(q, [*rec.sensors[:5], "left_toe"], t_ns=t)


def test_an_inconsistent_hip_swing_axis_is_rejected():
    m, rec, mounts, subj = functional_recording(0)
    q = rec.q_world_from_sensor.copy()
    a, b = window(m, "leg_swing_left")
    k = rec.sensors.index("left_lower_leg")
    # the shank also twists about its long axis as much as it swings: no single axis
    tt = np.arange(b - a) / 30.0
    twist = np.deg2rad(40.0) * np.sin(2 * np.pi * 0.9 * tt + 1.0)
    q[a:b, k] = rot.mul(q[a:b, k], rot.from_rotvec(twist[:, None] * np.array([0.0, 1.0, 0.0])))
    with pytest.raises(CalibrationRejected, match=r"^the left hip swing's axis is inconsistent .*: repeat it"):
        calibrate_functional(q, rec.sensors, m.meta["segments"], t_ns=rec.t_ns, subject=subj)


def test_a_missing_movement_is_rejected():
    m, rec, mounts, subj = functional_recording(0)
    windows = [s for s in m.meta["segments"] if s["name"] != "arm_swing_right"]
    with pytest.raises(CalibrationRejected, match="the right shoulder swing is missing"):
        calibrate_functional(rec.q_world_from_sensor, rec.sensors, windows, t_ns=rec.t_ns, subject=subj)


def test_apply_is_eq_7_2a_b():
    rng = np.random.default_rng(0)
    S = 6
    cal = AnatomyCalibration(
        sensors=tuple(f"s{i}" for i in range(S)),
        segments=("left_elbow", "right_elbow", "left_knee", "right_knee", "head", "pelvis"),
        q_segment_from_sensor=random_rotations(rng, S, 30),
        q_world_from_earth=ref.heading_rotation(rng.uniform(-0.1, 0.1, S)),
        q_reference_segment=random_rotations(rng, S, 10),
        method="static",
        quality={},
        t_ns=0,
        subject="x",
    )
    q = random_rotations(rng, 5 * S, 180).reshape(5, S, 4)
    R = rot.to_matrix
    expect = R(cal.q_world_from_earth)[None] @ R(q) @ np.swapaxes(R(cal.q_segment_from_sensor), -1, -2)[None]
    assert np.allclose(R(cal.apply(q)), expect, atol=1e-12)


def test_calibration_json_round_trips_and_refuses_another_sensor_set():
    rec, mounts, subj, a, b = _i_pose(0)
    cal = calibrate_static(rec.q_world_from_sensor[a:b], rec.sensors, t_ns=rec.t_ns[a:b], subject_id="demo/s01")
    d = json.loads(json.dumps(cal.to_json()))
    back = AnatomyCalibration.from_json(d, sensors=rec.sensors)
    assert back.sensors == cal.sensors and back.subject == "demo/s01" and back.method == "static"
    assert np.allclose(back.q_segment_from_sensor, cal.q_segment_from_sensor)
    with pytest.raises(ValueError, match="calibrate this subject again"):
        AnatomyCalibration.from_json(d, sensors=rec.sensors[:5])
    with pytest.raises(ValueError, match="version 9 is not supported"):
        AnatomyCalibration.from_json({**d, "version": 9})
