"""Offline runner (calibration, chunking, shapes), sharding, the Madgwick peer and the BROAD metric."""

from __future__ import annotations

import numpy as np
import pytest
from fusion_signals import synth, wobble

from imocap.core import rotations as rot
from imocap.core.calibration.triad import SensorCalibration, TriadCalibration, save_calibration
from imocap.core.fusion.madgwick import madgwick, triad
from imocap.core.fusion.metrics import error_angles, rmse_deg
from imocap.core.fusion.run import run_filter
from imocap.core.fusion.sharding import owns, parse_shard, shard_of, split


def test_chunked_run_equals_one_block_and_single_sensor_shapes_are_squeezed():
    d = synth(seconds=6.0, rate=100.0, rate_fn=wobble)
    whole = run_filter(d["acc"], d["gyr"], d["mag"], 100.0, chunk_size=10_000)
    parts = run_filter(d["acc"], d["gyr"], d["mag"], 100.0, chunk_size=137)
    assert np.array_equal(whole.q_world_from_sensor, parts.q_world_from_sensor)
    assert whole.q_world_from_sensor.shape == (600, 4) and whole.cov.shape == (600, 3, 3)
    assert whole.flags.dtype == np.uint16 and whole.gyro_bias.shape == (600, 3)


def test_calibration_file_is_applied_per_sensor_before_filtering(tmp_path):
    d = synth(seconds=4.0, rate=100.0, rate_fn=wobble, seed=1)
    S = np.array([[1.02, 0.01, 0.0], [0.0, 0.98, 0.02], [0.0, 0.0, 1.01]])
    cal = SensorCalibration(
        acc=TriadCalibration(S=S, b=[0.2, -0.1, 0.3]),
        gyr=TriadCalibration(b=[0.01, 0.0, -0.02]),
        mag=TriadCalibration(S=np.eye(3) * 1.1, b=[5.0, -3.0, 2.0]),
    )
    raw = {"acc": cal.acc.distort(d["acc"]), "gyr": cal.gyr.distort(d["gyr"]), "mag": cal.mag.distort(d["mag"])}
    path = save_calibration(tmp_path / "cal.json", {"wrist": cal})
    fixed = run_filter(
        raw["acc"][:, None], raw["gyr"][:, None], raw["mag"][:, None], 100.0, calibration=path, sensors=["wrist"]
    )
    clean = run_filter(d["acc"][:, None], d["gyr"][:, None], d["mag"][:, None], 100.0)
    assert np.max(np.abs(fixed.q_world_from_sensor - clean.q_world_from_sensor)) < 1e-9
    # a sensor absent from the file is identity
    other = run_filter(
        d["acc"][:, None], d["gyr"][:, None], d["mag"][:, None], 100.0, calibration=path, sensors=["ankle"]
    )
    assert np.array_equal(other.q_world_from_sensor, clean.q_world_from_sensor)


def test_unknown_filter_and_bad_shapes_are_reported():
    d = synth(seconds=1.0, rate=100.0)
    with pytest.raises(ValueError, match="unknown filter"):
        run_filter(d["acc"], d["gyr"], d["mag"], 100.0, filter="kalman")
    with pytest.raises(ValueError, match="share a shape"):
        run_filter(d["acc"][:50], d["gyr"], d["mag"], 100.0)


def test_shards_split_sensors_with_none_dropped_or_duplicated():
    keys = [(f"site/p{p}", s) for p in range(20) for s in ("pelvis", "head", "l_wrist", "r_wrist", "l_knee", "r_knee")]
    for n in (1, 2, 3, 7):
        parts = split(keys, n)
        flat = [k for part in parts for k in part]
        assert sorted(flat) == sorted(keys) and len(flat) == len(set(flat))
        for i, part in enumerate(parts):
            assert all(owns(s, x, (i, n)) for s, x in part)
    # stable across calls and processes (not Python's salted hash); roughly balanced
    assert shard_of("demo/s01", "pelvis", 5) == shard_of("demo/s01", "pelvis", 5)
    assert max(len(p) for p in split(keys, 3)) < 60


def test_parse_shard_accepts_i_of_n_and_explains_mistakes():
    assert parse_shard("1/3") == (1, 3)
    for bad in ("3/3", "1-3", "a/b", "0/0"):
        with pytest.raises(ValueError, match="shard"):
            parse_shard(bad)


def test_triad_start_and_madgwick_track_a_turning_sensor():
    q0 = rot.from_rotvec([0.4, -0.3, 2.0])
    d = synth(seconds=20.0, rate=200.0, q0=q0, rate_fn=lambda t: 0.3 * wobble(t), noise=True, seed=9)
    assert np.degrees(rot.angle_between(triad(d["acc"][0], d["mag"][0]), q0)) < 3.0
    q = madgwick(d["gyr"], d["acc"], d["mag"], 200.0, beta=0.1)
    err = np.degrees(rot.angle_between(q, d["q"]))
    assert np.sqrt(np.mean(err[400:] ** 2)) < 3.0


def test_error_angles_split_a_known_error_into_heading_and_inclination():
    q_gt = rot.from_rotvec([0.2, 0.1, 1.0])
    heading, tilt = np.radians(5.0), np.radians(3.0)
    q_est = rot.mul(rot.mul(rot.from_rotvec([0, 0, heading]), rot.from_rotvec([tilt, 0, 0])), q_gt)
    e = error_angles(q_est[None], q_gt[None])
    assert np.degrees(e["heading"][0]) == pytest.approx(5.0, abs=1e-6)
    assert np.degrees(e["inclination"][0]) == pytest.approx(3.0, abs=1e-6)
    q_gt_nan = np.array([q_gt, [np.nan] * 4])
    r = rmse_deg(np.array([q_est, q_est]), q_gt_nan, np.array([True, True]))
    assert r["heading"] == pytest.approx(5.0, abs=1e-6)  # the NaN ground truth sample drops out
