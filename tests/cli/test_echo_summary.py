"""`imocap echo`'s one-line summaries say what a message holds, bundles included."""

from __future__ import annotations

import numpy as np

from imocap.bus import codec, keys
from imocap.cli.echo import summary


def _imu(sensor: str, t0: int, T: int = 10) -> codec.ImuSamples:
    t = (t0 + np.arange(T)) * 1_000_000
    return codec.ImuSamples("demo/s01", sensor, t, np.zeros((T, 3)) + [0, 0, 9.81], np.zeros((T, 3)), np.ones((T, 3)))


def test_a_raw_bundle_line_counts_its_batches_sensors_samples_and_shows_the_first_values():
    payload = codec.encode_imu_bundle("demo/s01", [_imu("pelvis", 0), _imu("left_wrist", 0), _imu("pelvis", 10, 5)])
    line = summary(keys.imu_raw_bundle("demo/s01"), payload)
    assert line.startswith("mocap/demo/s01/imu/raw  ImuBundle 3 batches of 2 sensors, 25 samples t=0.000..0.014 s")
    assert "pelvis acc=(0, 0, 9.81)" in line


def test_an_orientation_bundle_and_a_broken_bundle_are_summed_up_without_a_traceback():
    o = codec.Orientations("demo/s01", "pelvis", np.arange(2), np.tile([1.0, 0, 0, 0], (2, 1)))
    line = summary(keys.imu_orientation_bundle("demo/s01"), codec.encode_orientation_bundle("demo/s01", [o]))
    assert "OrientationBundle 1 batches of 1 sensors, 2 samples" in line and "q=(1, 0, 0, 0)" in line
    assert "not a valid ImuBundle" in summary(keys.imu_raw_bundle("demo/s01"), b"\xff\xff")


def test_watching_one_sensor_finds_its_batches_in_the_subjects_bundles():
    from imocap.cli.echo import bundle_view, bundled_batches

    assert bundle_view("mocap/demo/s01/imu/left_wrist/raw") == ("mocap/demo/s01/imu/raw", "left_wrist")
    assert bundle_view("mocap/demo/*/imu/*/orientation") == ("mocap/demo/*/imu/orientation", "*")
    assert bundle_view("mocap/**") is None and bundle_view("mocap/demo/s01/imu/raw") is None
    payload = codec.encode_imu_bundle("demo/s01", [_imu("pelvis", 0), _imu("left_wrist", 0), _imu("left_wrist", 10)])
    got = bundled_batches(keys.imu_raw_bundle("demo/s01"), payload, "left_wrist")
    assert [k for k, _ in got] == ["mocap/demo/s01/imu/left_wrist/raw"] * 2
    assert summary(*got[1]).startswith("mocap/demo/s01/imu/left_wrist/raw  ImuBatch T=10 t=0.010..0.019 s")
    assert len(bundled_batches(keys.imu_raw_bundle("demo/s01"), payload, "*")) == 3
    assert bundled_batches(keys.imu_raw_bundle("demo/s01"), b"\xff", "*") == []  # garbage: nothing, no traceback
    assert bundled_batches(keys.imu_raw("demo/s01", "pelvis"), codec.encode(_imu("pelvis", 0)), "*") == []
