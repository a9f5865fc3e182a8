"""The streaming hub decoder: round trip, any chunking, resync, CRC, gaps, duplicates, clock, fuzz."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from imocap.core.hub.decoder import DecodedFrames, HubDecoder, ReferenceHubDecoder
from imocap.core.hub.faults import FaultLog, FaultRates, corrupt
from imocap.core.hub.frame import encode_frames
from imocap.core.hub.protocol import MAX_FRAME, frame_size


def frames(F=50, N=6, seq0=0, t0=0, period=1000, seed=0):
    rng = np.random.default_rng(seed)
    a = encode_frames(
        seq=np.arange(F) + seq0,
        time_us=t0 + np.arange(F) * period,
        node_ids=np.arange(1, N + 1),
        acc=rng.integers(-32768, 32768, (F, N, 3)),
        gyr=rng.integers(-32768, 32768, (F, N, 3)),
        mag=rng.integers(-32768, 32768, (F, N, 3)),
        temp=rng.integers(-32768, 32768, (F, N)),
        status=rng.integers(0, 64, (F, N)),
    )
    return a, a.tobytes()


def decode_all(data: bytes, chunks=(4096,), cls=HubDecoder):
    d = cls()
    out, i, k = [], 0, 0
    while i < len(data):
        n = chunks[k % len(chunks)]
        out.append(d.feed(data[i : i + n]))
        i += n
        k += 1
    out.append(d.flush())
    return DecodedFrames.concat(out), d.stats


def test_frames_round_trip_exactly():
    a, data = frames()
    got, stats = decode_all(data)
    assert got.n_frames == 50 and got.n_records == 300
    assert np.array_equal(got.seq, np.arange(50)) and np.array_equal(got.t_ns, np.arange(50) * 1_000_000)
    rec = a["records"].reshape(-1)
    for k in ("node_id", "status", "acc", "gyr", "mag", "temp"):
        assert np.array_equal(getattr(got, k), rec[k])
    assert stats.crc_errors == stats.resyncs == stats.skipped_bytes == 0


def test_one_byte_at_a_time_gives_the_same_frames_as_one_buffer():
    _, data = frames(20)
    whole, _ = decode_all(data, (len(data),))
    tiny, _ = decode_all(data, (1,))
    odd, _ = decode_all(data, (7, 1, 300, 2))
    assert whole.equals(tiny) and whole.equals(odd)


def test_garbage_before_a_frame_is_skipped_and_counted_as_one_resync():
    _, data = frames(3)
    got, stats = decode_all(b"\x00\xa5\x5a\x07garbage" + data)
    assert got.n_frames == 3 and stats.resyncs == 1 and stats.skipped_bytes == 11 and stats.bad_headers == 1


def test_bad_crc_is_rejected_and_the_next_frame_still_found():
    _, data = frames(3)
    L = frame_size(6)
    bad = bytearray(data)
    bad[L + 20] ^= 0x10  # corrupt frame 1
    got, stats = decode_all(bytes(bad))
    assert np.array_equal(got.seq, [0, 2]) and stats.crc_errors == 1
    assert stats.gap_events == 1 and stats.missing_frames == 1


def test_impossible_node_count_is_a_bad_header_not_a_wait():
    _, data = frames(2)
    bad = bytearray(data)
    bad[10] = 200  # node count > 16
    got, stats = decode_all(bytes(bad))
    assert np.array_equal(got.seq, [1]) and stats.bad_headers >= 1


def test_duplicates_are_dropped_and_counted():
    _, data = frames(3)
    L = frame_size(6)
    got, stats = decode_all(data[: 2 * L] + data[L : 2 * L] + data[2 * L :])
    assert np.array_equal(got.seq, [0, 1, 2]) and stats.duplicates == 1


def test_sequence_and_hub_clock_unwrap_across_their_wraps():
    _, data = frames(40, seq0=65520, t0=2**32 - 10_000, period=1000)
    got, stats = decode_all(data)
    assert np.array_equal(got.seq, 65520 + np.arange(40))
    assert np.all(np.diff(got.t_ns) == 1_000_000) and stats.clock_jumps == 0


def test_a_hub_clock_jump_is_counted_and_hub_time_stays_continuous():
    a, _ = frames(30)
    a["time_us"][15:] += 500_000  # +0.5 s glitch
    from imocap.core.hub.protocol import crc16

    raw = a.view(np.uint8).reshape(30, -1)
    a["crc"] = [crc16(r[2:-2].tobytes()) for r in raw]
    got, stats = decode_all(a.tobytes())
    assert stats.clock_jumps == 1 and np.all(np.diff(got.t_ns) == 1_000_000)


def test_a_hub_restart_starts_a_new_epoch_without_losing_frames():
    _, d1 = frames(10, seq0=40000)
    _, d2 = frames(10, seq0=0)
    got, stats = decode_all(d1 + d2)
    assert got.n_frames == 20 and stats.hub_restarts == 1 and np.all(np.diff(got.seq) == 1)


def test_frames_with_different_node_counts_in_one_buffer():
    a, d1 = frames(3, N=6)
    _, d2 = frames(3, N=2, seq0=3, t0=3000)
    got, _ = decode_all(d1 + d2)
    assert got.n_frames == 6 and got.n_records == 24
    assert np.array_equal(np.bincount(got.frame), [6, 6, 6, 2, 2, 2])


@st.composite
def corrupted_stream(draw):
    F = draw(st.integers(1, 40))
    N = draw(st.integers(0, 16))
    seed = draw(st.integers(0, 2**31))
    rates = FaultRates(
        flip=draw(st.floats(0, 0.5)),
        drop=draw(st.floats(0, 0.5)),
        garbage=draw(st.floats(0, 0.5)),
        truncate=draw(st.floats(0, 0.3)),
        garbage_max=draw(st.integers(1, 2 * MAX_FRAME)),
    )
    a, data = frames(F, N, seed=seed)
    offsets = np.arange(F + 1) * frame_size(N)
    bad, intact = corrupt(data, offsets, rates, np.random.default_rng(seed), FaultLog())
    chunks = tuple(draw(st.lists(st.integers(1, 700), min_size=1, max_size=5)))
    return a, bad, intact, chunks


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(corrupted_stream())
def test_fuzz_corrupted_streams_never_raise_and_every_intact_frame_is_recovered(case):
    a, bad, intact, chunks = case
    got, stats = decode_all(bad, chunks)
    decoded = set(got.seq.tolist())
    lost = set(np.flatnonzero(intact).tolist()) - decoded
    # The one loss no decoder can avoid: a damaged frame that still reads as valid because a dropped byte made it
    # end on the next frame's first sync byte (found by this test: frame 24 lost a byte, its last byte then was
    # the 0xA5 that starts frame 25 and its CRC still matched; taking frame 24 leaves frame 25 without its sync).
    swallowed = {k for k in lost if k - 1 in decoded and not intact[k - 1]}
    assert lost == swallowed, f"intact frame(s) {sorted(lost - swallowed)} lost"
    # and the vectorised decoder agrees with the plain reference, counters included
    ref, ref_stats = decode_all(bad, chunks, ReferenceHubDecoder)
    assert got.equals(ref) and stats == ref_stats


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=3000), st.lists(st.integers(1, 500), min_size=1, max_size=4))
def test_fuzz_random_bytes_never_raise_and_match_the_reference(data, chunks):
    got, stats = decode_all(data, tuple(chunks))
    ref, ref_stats = decode_all(data, tuple(chunks), ReferenceHubDecoder)
    assert got.equals(ref) and stats == ref_stats
    assert stats.skipped_bytes + stats.frames * 0 <= len(data)


@settings(max_examples=30, deadline=None)
@given(chunks=st.lists(st.integers(1, 900), min_size=1, max_size=12), group=st.integers(1, 7))
def test_reads_fed_together_give_each_frame_the_receive_time_of_the_read_that_completed_it(chunks, group):
    _, data = frames(F=40, N=3)
    reads, i, k = [], 0, 0
    while i < len(data):
        n = chunks[k % len(chunks)]
        reads.append((data[i : i + n], 1000 + k))  # receive time: the read's number
        i += n
        k += 1
    for cls in (HubDecoder, ReferenceHubDecoder):
        one, together = cls(), cls()
        a = DecodedFrames.concat([one.feed(d, rx) for d, rx in reads])
        b = DecodedFrames.concat([together.feed_reads(reads[j : j + group]) for j in range(0, len(reads), group)])
        assert a.equals(b) and a.n_frames == 40, cls.__name__
        assert together.buffered == one.buffered == 0
