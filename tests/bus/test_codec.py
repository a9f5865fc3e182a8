"""Every message round-trips through protobuf with its arrays intact; decode picks the type by key."""

from __future__ import annotations

import numpy as np
import pytest

from imocap.bus import codec, keys

rng = np.random.default_rng(0)


def test_imu_batch_round_trips_with_nan_for_absent_magnetometer():
    T = 10
    mag = rng.normal(size=(T, 3))
    mag[1::2] = np.nan
    s = codec.ImuSamples(
        "demo/s01",
        "left_wrist",
        np.arange(T) * 1_000_000,
        rng.normal(size=(T, 3)),
        rng.normal(size=(T, 3)),
        mag,
        temp=np.full(T, 30.5),
        status=np.arange(T),
        rx_ns=np.arange(T) + 7,
        seq=np.arange(T) + 2**40,
        node_id=3,
        hub_id=1,
        part="mpu9150",
        calibrated=True,
    )
    back = codec.decode(keys.imu_raw("demo/s01", "left_wrist"), codec.encode(s))
    for f in ("t_ns", "acc", "gyr", "temp", "status", "rx_ns", "seq"):
        assert np.array_equal(getattr(back, f), getattr(s, f)), f
    assert np.array_equal(np.isnan(back.mag), np.isnan(mag)) and np.allclose(back.mag[::2], mag[::2])
    assert (back.node_id, back.part, back.calibrated, len(back)) == (3, "mpu9150", True, T)


def test_orientation_segments_joints_pose_round_trip():
    T = 4
    o = codec.Orientations(
        "a/b",
        "head",
        np.arange(T),
        rng.normal(size=(T, 4)),
        cov=rng.normal(size=(T, 3, 3)),
        gyr_bias=rng.normal(size=(T, 3)),
        flags=np.ones(T),
        filter="ekf2/1",
    )
    b = codec.decode(keys.imu_orientation("a/b", "head"), codec.encode(o))
    assert np.array_equal(b.cov, o.cov) and b.filter == "ekf2/1"
    s = codec.Segments(
        "a/b",
        ["pelvis", "head"],
        np.arange(T),
        rng.normal(size=(T, 2, 4)),
        sigma=rng.random((T, 2)),
        stale=rng.random((T, 2)) > 0.5,
    )
    b = codec.decode(keys.segments("a/b"), codec.encode(s))
    assert np.array_equal(b.q_world_from_segment, s.q_world_from_segment) and np.array_equal(b.stale, s.stale)
    assert b.mag_disturbed is None  # an older producer's frames: no bits
    s.mag_disturbed = np.array([[True, False], [False, False], [False, True], [True, True]])
    b = codec.decode(keys.segments("a/b"), codec.encode(s))
    assert np.array_equal(b.mag_disturbed, s.mag_disturbed)
    j = codec.Joints("a/b", ["left_knee"], ["ZXY"], np.arange(T), rng.normal(size=(T, 1, 3)))
    b = codec.decode(keys.joints("a/b"), codec.encode(j))
    assert np.array_equal(b.angles, j.angles) and b.sigma is None
    p = codec.Pose(
        "a/b",
        123,
        rng.normal(size=(24, 3)),
        sigma_aleatoric=rng.random((24, 3)),
        mode="full",
        model_id="birae/1",
        latency_ns=5,
    )
    b = codec.decode(keys.pose("a/b"), codec.encode(p))
    assert np.array_equal(b.joint_rotvec, p.joint_rotvec) and b.sigma_epistemic is None and b.model_id == "birae/1"


def test_event_and_status_are_plain_protobuf():
    e = codec.Event(subject="a/b", kind=codec.Event.SENSOR_LOST, message="gone", values={"silent_s": 1.5})
    assert codec.decode(keys.events("a/b"), codec.encode(e)).values["silent_s"] == 1.5
    s = codec.Status(service="ingest", state=codec.Status.RUNNING, counters={"frames": 7})
    assert codec.decode(keys.status("ingest", "x"), codec.encode(s)).counters["frames"] == 7


def test_wrong_shapes_and_bad_payloads_raise_codec_errors_that_name_the_field():
    s = codec.ImuSamples("a/b", "x", np.arange(3), np.zeros((2, 3)), np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(codec.CodecError, match="ImuBatch.acc"):
        codec.encode(s)
    with pytest.raises(codec.CodecError, match="not a valid ImuBatch"):
        codec.decode(keys.imu_raw("a/b", "x"), b"\xff\xff\xff")
    with pytest.raises(codec.CodecError, match="no message"):
        codec.decode("some/other/key", b"")


def test_raw_and_orientation_are_written_packed_and_messages_of_earlier_writers_are_still_read():
    key, okey = keys.imu_raw("a/b", "x"), keys.imu_orientation("a/b", "x")
    acc, gyr = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
    s = codec.ImuSamples("a/b", "x", np.arange(3) + 5, acc, gyr, np.ones((3, 3)))
    m = codec.ImuBatch.FromString(codec.encode(s))
    assert m.layout == codec.LAYOUT and len(m.acc_le) == 3 * 3 * 8 and len(m.acc) == 0
    back = codec.decode(key, codec.encode(s))
    back.acc[0, 0] = 1.0  # decoded arrays are the caller's own
    assert codec.first_hub_time(m) == 5 and np.isnan(back.temp).all() and back.rx_ns is None
    # layout 0: the repeated fields, as recordings made before the packed layout hold them
    old = codec.ImuBatch(subject="a/b", sensor="x", t_ns=[5, 6], acc=[1.0] * 6, gyr=[2.0] * 6, rx_ns=[7, 8])
    b0 = codec.decode(key, old.SerializeToString())
    assert np.array_equal(b0.acc, np.ones((2, 3))) and np.array_equal(b0.rx_ns, [7, 8]) and np.isnan(b0.mag).all()
    assert codec.first_hub_time(old) == 5
    o = codec.Orientations("a/b", "x", np.arange(2), np.tile([1.0, 0, 0, 0], (2, 1)), flags=np.array([3, 4]))
    o0 = codec.OrientationBatch(subject="a/b", sensor="x", t_ns=[0, 1], q_world_from_sensor=[1.0, 0, 0, 0] * 2)
    for payload in (codec.encode(o), o0.SerializeToString()):
        ob = codec.decode(okey, payload)
        assert np.array_equal(ob.q_world_from_sensor, o.q_world_from_sensor) and ob.cov is None
    # printing shows values, not bytes
    text = codec.decode_message(key, codec.encode(s))
    assert list(text.t_ns) == [5, 6, 7] and len(text.acc) == 9 and text.acc_le == b"" and text.layout == 0


def test_a_packed_array_of_the_wrong_size_or_a_newer_layout_is_refused_by_name():
    key = keys.imu_raw("a/b", "x")
    bad = codec.ImuBatch(layout=codec.LAYOUT, t_ns_le=np.arange(2, dtype="<i8").tobytes(), acc_le=b"\0" * 40)
    with pytest.raises(codec.CodecError, match="ImuBatch.acc: 40 bytes"):
        codec.decode(key, bad.SerializeToString())
    with pytest.raises(codec.CodecError, match="ImuBatch.t_ns: 7 bytes"):
        codec.decode(key, codec.ImuBatch(layout=codec.LAYOUT, t_ns_le=b"\0" * 7).SerializeToString())
    with pytest.raises(codec.CodecError, match="layout 3 is newer"):
        codec.decode(keys.imu_orientation("a/b", "x"), codec.OrientationBatch(layout=3).SerializeToString())


def test_a_bundle_carries_each_sensors_batch_as_its_own_key_would_and_refuses_a_bad_one_by_name():
    subject = "demo/s01"
    batches = [
        codec.ImuSamples(subject, name, np.arange(T) + 10 * i, rng.normal(size=(T, 3)), rng.normal(size=(T, 3)),
                         rng.normal(size=(T, 3)), seq=np.arange(T, dtype=np.uint64), node_id=i + 1, calibrated=i == 1)
        for i, (name, T) in enumerate([("pelvis", 10), ("left_wrist", 10), ("pelvis", 3)])
    ]  # fmt: skip
    key = keys.imu_raw_bundle(subject)
    assert key == "mocap/demo/s01/imu/raw" and keys.parse(key).kind == "raw_bundle"
    back = codec.decode(key, codec.encode_imu_bundle(subject, batches))
    assert [(b.sensor, len(b), b.node_id, b.calibrated) for b in back] == [
        ("pelvis", 10, 1, False), ("left_wrist", 10, 2, True), ("pelvis", 3, 3, False)
    ]  # fmt: skip
    for b, s in zip(back, batches, strict=True):
        for f in ("t_ns", "acc", "gyr", "mag", "seq"):
            assert np.array_equal(getattr(b, f), getattr(s, f)), f
    one = codec.decode(keys.imu_raw(subject, "pelvis"), codec.encode(batches[0]))
    assert codec.ImuBundle.FromString(codec.encode_imu_bundle(subject, batches)).batches[0].SerializeToString() == (
        codec.encode(batches[0])
    ) and np.array_equal(one.acc, back[0].acc)  # a bundled batch is the per-sensor message, byte for byte
    o = codec.Orientations(subject, "pelvis", np.arange(2), np.tile([1.0, 0, 0, 0], (2, 1)), flags=np.array([3, 4]))
    okey = keys.imu_orientation_bundle(subject)
    (ob,) = codec.decode(okey, codec.encode_orientation_bundle(subject, [o]))
    assert ob.sensor == "pelvis" and np.array_equal(ob.flags, [3, 4])
    text = codec.decode_message(okey, codec.encode_orientation_bundle(subject, [o]))
    assert list(text.batches[0].flags) == [3, 4] and text.batches[0].flags_le == b""  # printing shows values
    assert codec.decode(key, codec.ImuBundle(subject=subject).SerializeToString()) == []
    bad = codec.ImuBundle(subject=subject, batches=[codec.ImuBatch(layout=codec.LAYOUT, t_ns_le=b"\0" * 7)])
    with pytest.raises(codec.CodecError, match="ImuBatch.t_ns: 7 bytes"):
        codec.decode(key, bad.SerializeToString())
    with pytest.raises(codec.CodecError, match="not a valid ImuBundle"):
        codec.decode(key, b"\xff\xff\xff")


def test_a_bundle_decoded_at_once_equals_batch_by_batch_and_a_batch_too_short_is_refused_not_shifted():
    subject, T = "demo/s01", 4
    batches = [
        codec.ImuSamples(subject, f"s{i}", np.arange(T) + i, rng.normal(size=(T, 3)), rng.normal(size=(T, 3)),
                         rng.normal(size=(T, 3)), temp=np.full(T, 20.0 + i), status=np.full(T, i), rx_ns=np.arange(T),
                         seq=np.arange(T, dtype=np.uint64) + i, node_id=i + 1, part="icm20602_mmc3416")
        for i in range(3)
    ]  # fmt: skip
    payload = codec.encode_imu_bundle(subject, batches)
    one_by_one = [codec._imu_samples(b, True) for b in codec.ImuBundle.FromString(payload).batches]
    for extras in (True, False):
        for got, ref in zip(codec.decode_imu_bundle(payload, extras=extras), one_by_one, strict=True):
            assert (got.sensor, got.node_id, got.part) == (ref.sensor, ref.node_id, ref.part)
            for f in ("t_ns", "acc", "gyr", "mag", "rx_ns") + (("temp", "status", "seq") if extras else ()):
                assert np.array_equal(getattr(got, f), getattr(ref, f)), f
            assert extras or got.temp is None
    m = codec.ImuBundle.FromString(payload)
    m.batches[0].acc_le = m.batches[0].acc_le[:-24]  # one sample short here, one too many in the next:
    m.batches[1].acc_le = m.batches[1].acc_le + bytes(24)  # the total fits, the rows would shift
    with pytest.raises(codec.CodecError, match="ImuBatch.acc: 72 bytes"):
        codec.decode_imu_bundle(m.SerializeToString())
