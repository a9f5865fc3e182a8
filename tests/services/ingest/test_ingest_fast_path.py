"""The ingest's frame path (HubDecoder._scan_frames, IngestPipeline's frames, bundles from columns) against the
general path, its reference: random hub streams, with the faults a hub link has, in random reads, through
both; every output, counter and bundle byte must be equal (fast; no router)."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from imocap.bus.codec import encode_imu_bundle
from imocap.core.calibration.triad import SensorCalibration, TriadCalibration
from imocap.core.hub.decoder import HubDecoder
from imocap.core.hub.faults import FaultRates, corrupt
from imocap.core.hub.frame import encode_frames, random_frames
from services.ingest.config import load_ingest_config
from services.ingest.pipeline import IngestPipeline

NODES = "1=a,2=b,3=c,4=demo/s02:d,5=demo/s02:e,6=f"
#: Kinds of stream segment: mostly the live case, then each thing that must leave the frame path.
SEGMENTS = ("live", "live", "live", "missing_node", "unknown_node", "reordered", "node_error", "duplicate", "gap",
            "restart", "corrupt", "jitter")  # fmt: skip


def _segment(kind: str, rng: np.random.Generator, seq: int, t_us: int) -> tuple[bytes, int, int]:
    """Frames of one kind from ``seq`` and hub time ``t_us``; returns them and where the next segment starts."""
    F = int(rng.integers(1, 25))
    ids = np.arange(1, 7)
    if kind == "missing_node":
        ids = np.delete(ids, int(rng.integers(0, 6)))
    elif kind == "unknown_node":
        ids = np.append(ids, 9)
    elif kind == "reordered":
        ids = rng.permutation(ids)
    N = ids.shape[0]
    status = rng.choice([3, 3, 1, 2, 0], (F, N))  # magnetometer and temperature valid or not
    if kind == "node_error":
        status[rng.random((F, N)) < 0.2] |= 0x20
    steps = np.ones(F, np.int64)
    if kind == "gap":
        steps[int(rng.integers(0, F))] = int(rng.integers(2, 6))
    seqs = seq + np.cumsum(steps) - 1
    times = t_us + (seqs - seq) * 1000
    if kind == "jitter":
        times = times + rng.integers(-200, 200, F)
    if kind == "restart":
        seqs, times = np.arange(F) + int(rng.integers(0, 100)), np.arange(F) * 1000 + 5
    a = encode_frames(
        seq=seqs, time_us=times, node_ids=ids,
        acc=rng.integers(-4000, 4000, (F, N, 3)), gyr=rng.integers(-4000, 4000, (F, N, 3)),
        mag=rng.integers(-4000, 4000, (F, N, 3)), temp=rng.integers(0, 999, (F, N)), status=status,
    )  # fmt: skip
    data = a.tobytes()
    if kind == "duplicate":
        i = int(rng.integers(0, F)) * a.itemsize
        data = data[: i + a.itemsize] + data[i:]
    if kind == "corrupt":
        rates = FaultRates(flip=0.1, drop=0.1, garbage=0.1, truncate=0.1)
        data, _ = corrupt(data, np.arange(F + 1) * a.itemsize, rates, rng)
    nxt = int(seqs[-1]) + 1
    return data, nxt, int(times[-1]) + 1000 if kind != "restart" else nxt * 1000


def _stream(seed: int, n_segments: int) -> bytes:
    rng = np.random.default_rng(seed)
    out, seq, t = [], 100, 0
    for _ in range(n_segments):
        data, seq, t = _segment(str(rng.choice(SEGMENTS)), rng, seq, t)
        out.append(data)
    return b"".join(out)


def _reads(data: bytes, rng: np.random.Generator, frame_bytes: int) -> list[list[tuple[bytes, int]]]:
    """``data`` in reads (whole frames mostly, sometimes cut anywhere), grouped as the service decodes them."""
    reads, i, rx = [], 0, 1_000_000_000
    while i < len(data):
        n = frame_bytes * int(rng.integers(1, 5)) if rng.random() < 0.7 else int(rng.integers(1, 3 * frame_bytes))
        reads.append((data[i : i + n], rx))
        i += n
        rx += int(rng.integers(0, 3_000_000))
    groups, j = [], 0
    while j < len(reads):
        k = int(rng.integers(1, 6))
        groups.append(reads[j : j + k])
        j += k
    return groups


def _same_batches(a, b) -> None:
    assert (a.node, a.counts, a.hub_id) == (b.node, b.counts, b.hub_id)
    assert a.columns.keys() == b.columns.keys()
    for f in a.columns:
        x, y = a.columns[f], b.columns[f]
        assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), f


def _same_state(ref: IngestPipeline, fast: IngestPipeline) -> None:
    for f in ("samples_in", "last_rx", "_n", "_oldest_rx"):
        assert np.array_equal(getattr(ref, f), getattr(fast, f)), f
    for f in ("unknown_records", "unknown_nodes", "hub_id"):
        assert getattr(ref, f) == getattr(fast, f), f
    assert ref.records_to_next_batch() == fast.records_to_next_batch()


def _bundles_by_codec(pipe: IngestPipeline, batches) -> list[tuple[str, bytes]]:
    by_subject: dict[str, list] = {}
    for s in pipe.writer.samples(batches):
        by_subject.setdefault(s.subject, []).append(s)
    return [(subject, encode_imu_bundle(subject, group)) for subject, group in by_subject.items()]


def _run_both(data: bytes, seed: int, calibrations=None) -> int:
    """Feed ``data`` through the general path and the frame path; compare after every step. Returns how many
    decodes the frame path took."""
    batch = int(np.random.default_rng(seed).integers(1, 13))
    cfg = load_ingest_config({"ingest": {"batch_samples": batch}}, {}, port="x", nodes=NODES)
    ref_dec, fast_dec = HubDecoder(fast=False), HubDecoder()
    ref, fast = IngestPipeline(cfg, calibrations, fast=False), IngestPipeline(cfg, calibrations)
    taken = [0]
    take = fast._take_frames

    def counted(fr, plan):
        taken[0] += 1
        return take(fr, plan)

    fast._take_frames = counted
    rng = np.random.default_rng(seed)
    now = 0
    for group in _reads(data, rng, random_frames(1, 6).itemsize):
        a, b = ref_dec.feed_reads(group), fast_dec.feed_reads(group)
        assert a.equals(b) and ref_dec.stats == fast_dec.stats and ref_dec.buffered == fast_dec.buffered
        got = [(ref.batches(a), fast.batches(b))]
        now = group[-1][1] + int(rng.integers(0, 30_000_000))
        got.append((ref.due_batches(now), fast.due_batches(now)))
        for x, y in got:
            _same_batches(x, y)
            assert fast.writer.bundles(y) == _bundles_by_codec(ref, x)
        _same_state(ref, fast)
    a, b = ref_dec.flush(now), fast_dec.flush(now)
    assert a.equals(b) and ref_dec.stats == fast_dec.stats
    _same_batches(ref.batches(a), fast.batches(b))
    x, y = ref.all_batches(), fast.all_batches()
    _same_batches(x, y)
    assert fast.writer.bundles(y) == _bundles_by_codec(ref, x)
    _same_state(ref, fast)
    return taken[0]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), n_segments=st.integers(1, 12))
def test_frame_path_equals_the_general_path_on_faulty_streams(seed, n_segments):
    _run_both(_stream(seed, n_segments), seed)


def test_frame_path_takes_the_live_stream_and_equals_the_general_path():
    data = random_frames(400, 6, seed=3).tobytes()
    for seed in range(3):
        assert _run_both(data, seed) > 20


def test_a_calibrated_node_leaves_the_frame_path_with_equal_results():
    cal = {"b": SensorCalibration(acc=TriadCalibration(S=np.diag([1.1, 0.9, 1.0]), b=[0.1, 0.0, -0.2]))}
    assert _run_both(_stream(7, 6), 7, cal) == 0
