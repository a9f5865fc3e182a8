"""The fusion service process on a real router, fed by the test: bad input does not stop it and loses nothing."""

from __future__ import annotations

import time

import numpy as np
import pytest

from imocap.bus import keys
from imocap.bus.codec import ImuBatch, ImuSamples, encode_imu, encode_imu_bundle
from imocap.bus.lossless import declare_lossless_publisher
from imocap.core.fusion.flags import Flag

pytestmark = pytest.mark.integration

SUBJECT = "test/p01"
RATE = 100.0


def _batch(sensor: str, i0: int, n: int, *, acc=None, gyr=None, mag=None, t=None) -> ImuSamples:
    """n samples at rest (gravity up, field north and down) from sample index i0, 100 Hz."""
    t_ns = np.arange(i0, i0 + n, dtype=np.int64) * 10_000_000 if t is None else np.asarray(t, np.int64)
    rest = np.tile([0.0, 0.0, 9.81], (n, 1))
    field = np.tile([0.0, 20.0, -40.0], (n, 1))
    return ImuSamples(
        subject=SUBJECT,
        sensor=sensor,
        t_ns=t_ns,
        acc=rest if acc is None else acc,
        gyr=np.zeros((n, 3)) if gyr is None else gyr,
        mag=field if mag is None else mag,
        rx_ns=np.full(n, time.time_ns(), np.int64),
    )


def test_nan_inf_garbage_and_backward_time_are_flagged_or_skipped_and_the_service_keeps_fusing(
    router, processes, collector, bus_session, tmp_path
):
    got = collector(keys.pattern("orientation", subject=SUBJECT))
    status = collector(keys.pattern("status", service="fusion"), lossless=False)
    fus = processes.start(
        "fusion", "fusion", "serve", "--router", router.endpoint, "--state-dir", str(tmp_path / "state")
    )
    fus.wait_for("fusion: shard 0/1")
    pub = declare_lossless_publisher(bus_session, keys.imu_raw(SUBJECT, "head"))
    sent = []

    def put(b: ImuSamples) -> None:
        pub.put(encode_imu(b))
        sent.append(b)

    i = 0
    for _ in range(30):  # 3 s at rest
        put(_batch("head", i, 10))
        i += 10
    nan = np.full((10, 3), np.nan)
    put(_batch("head", i, 10, acc=nan, gyr=nan, mag=nan))  # a broken node: everything NaN
    i += 10
    inf = np.full((10, 3), np.inf)
    put(_batch("head", i, 10, acc=inf, gyr=inf))  # overflowed readings
    i += 10
    pub.put(b"\xff\xfe garbage, not protobuf")  # undecodable payload
    pub.put(ImuBatch(t_ns=[1, 2, 3], acc=[1.0] * 5).SerializeToString())  # arrays of the wrong length
    put(_batch("head", i, 10, t=np.arange(i - 40, i - 30) * 10_000_000))  # time went backwards
    for _ in range(20):
        put(_batch("head", i, 10))
        i += 10
    expected = sum(len(b) for b in sent)
    assert got.wait(lambda c: c.n_samples() >= expected, timeout=20), f"{got.n_samples()} of {expected} orientations"
    assert fus.proc.poll() is None, "the service died"
    msgs = got.snapshot()[keys.imu_orientation(SUBJECT, "head")]
    t = np.concatenate([m.t_ns for m in msgs])
    q = np.concatenate([m.q_world_from_sensor for m in msgs])
    flags = np.concatenate([m.flags for m in msgs])
    assert np.array_equal(t, np.concatenate([b.t_ns for b in sent])), "one orientation per raw sample, same times"
    assert np.all(np.isfinite(q)) and np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-9)
    assert np.all(np.isfinite(np.concatenate([m.cov for m in msgs])))
    nan_rows, inf_rows, back_rows = slice(300, 310), slice(310, 320), slice(320, 330)
    assert np.all(flags[nan_rows] & (Flag.GYR_INVALID | Flag.ACC_INVALID | Flag.MAG_INVALID))
    assert np.all(flags[inf_rows] & (Flag.GYR_INVALID | Flag.ACC_INVALID))
    assert np.all(flags[back_rows] & Flag.TIME_BACKWARDS)
    # at rest with gravity up and the field north: the orientation stays near identity throughout
    # (the heading reference is the field; a few degrees of convergence transient at most)
    angle = np.degrees(2 * np.arccos(np.clip(np.abs(q[-1, 0]), 0, 1)))
    assert angle < 2.0, f"final orientation {angle:.2f}° from identity at rest"

    def counters(c):
        sts = [m for ms in c.snapshot().values() for m in ms]
        return sts[-1].counters if sts else {}

    assert status.wait(lambda c: counters(c).get("messages_bad", 0) == 2, timeout=5), counters(status)
    assert "undecodable message" in fus.output


def test_a_bundle_is_fused_under_its_keys_subject_and_a_batch_of_a_bad_sensor_name_is_skipped(
    router, processes, collector, bus_session, tmp_path
):
    """The key is authoritative (as for per-sensor keys): a bundle replayed under another subject, whose batches
    still name the old one, is fused under the key's. A sensor name comes from the payload here, so one that is
    not a key chunk (it would name checkpoint files) is refused, and the other batches go on."""
    subject = "test/p02"
    got = collector(keys.pattern("orientation_bundle", subject=subject))
    other = collector("mocap/other/**")
    fus = processes.start(
        "fusion", "fusion", "serve", "--router", router.endpoint, "--state-dir", str(tmp_path / "state")
    )
    fus.wait_for("fusion: shard 0/1")
    pub = declare_lossless_publisher(bus_session, keys.imu_raw_bundle(subject))
    for k in range(30):
        head, bad = _batch("head", 10 * k, 10), _batch("../evil", 10 * k, 10)
        head.subject = bad.subject = "other/old"  # as a replay under a new subject leaves the batches
        pub.put(encode_imu_bundle("other/old", [head, bad]))
    assert got.wait(lambda c: c.n_samples() >= 300, timeout=20), f"{got.n_samples()} of 300 orientations"
    msgs = got.snapshot()
    assert list(msgs) == [keys.imu_orientation(subject, "head")] and got.bundles >= 1
    assert np.array_equal(np.concatenate([m.t_ns for m in msgs[keys.imu_orientation(subject, "head")]]),
                          np.arange(300) * 10_000_000)  # fmt: skip
    assert other.n_samples() == 0 and fus.proc.poll() is None
    assert "bad sensor name" in fus.output and not (tmp_path / "evil").exists()
