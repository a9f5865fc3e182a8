"""SegmentTrackerBank: the bank of N subjects emits exactly what N SegmentTrackers emit, frame for frame,
on streams with different timing and batching, gaps, stale sensors, time jumps, bad samples and drift
corrections."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from anatomy_helpers import rest_walk_recording, window  # noqa: E402

from imocap.core import rotations as rot  # noqa: E402
from imocap.core.anatomy import reference as ref  # noqa: E402
from imocap.core.anatomy.bank import SegmentTrackerBank  # noqa: E402
from imocap.core.anatomy.calibration import calibrate_static  # noqa: E402
from imocap.core.anatomy.timeline import SegmentBlock, SegmentTracker  # noqa: E402

# Equal within 1e-12: the bank runs the tracker's arithmetic element for element; the margin only
# allows for a different order of a 4-term sum inside numpy on differently shaped batches.
TOL = 1e-12
# s; messages of up to 11 samples at 30 Hz arrive up to 0.4 s apart between sensors
STALE_S = 0.5


def _subject_streams(k: int, rng: np.random.Generator):
    """Calibration and per-sensor (t_ns, q, cov, acc) messages of subject k, all different in timing."""
    m, rec, subj = rest_walk_recording()
    a, b = window(m, "i_pose")
    q = rec.q_world_from_sensor
    cal = calibrate_static(q[a:b], rec.sensors, t_ns=rec.t_ns[a:b], subject=subj)
    T, S = q.shape[:2]
    drift_deg = rng.uniform(-6, 6, S)
    drift = np.deg2rad(drift_deg)[None] * np.linspace(0, 1, T)[:, None]
    q_seen = rot.mul(ref.heading_rotation(drift), q)
    t = rec.t_ns + int(k * 7_300_000) + 10**12  # each subject's hub clock is offset
    if k % 3 == 2:  # a gap of 3 s in every sensor: the grid restarts (time_jump)
        t = t + np.where(np.arange(T) >= T // 2, 3 * 10**9, 0)
    cov = np.tile(np.eye(3) * (1e-4 * (1 + k)), (T, S, 1, 1))
    messages = []
    for s, name in enumerate(rec.sensors):
        lag = int(rng.integers(0, 3))  # this sensor's messages arrive a little late
        i = 0
        while i < T:
            n = int(rng.integers(1, 12))
            j = min(i + n, T if i >= T // 2 else T // 2)  # every sensor's messages break at T // 2
            sl = slice(i, j)
            if k % 2 == 1 and s == 3 and 200 <= i < 260:  # a sensor silent for 2 s: stale frames
                i = j
                continue
            qq = q_seen[sl, s].copy()
            if rng.random() < 0.02:
                qq[0] = np.nan  # a NaN sample, dropped and counted
            arrive = j + lag + (30 if k % 3 == 2 and i >= T // 2 else 0)  # after the gap: all late
            messages.append(
                (arrive, name, t[sl], qq, cov[sl, s] if k % 2 == 0 else None, rec.acc[sl, s] if k % 4 < 2 else None)
            )
            if rng.random() < 0.03:  # a repeated batch (time going backwards), dropped and counted
                messages.append((j + lag, name, t[sl], qq, None, None))
            i = j
    messages.append((T // 3, "no_such_sensor", t[:5], q[:5, 0], None, None))
    messages.sort(key=lambda x: x[0])
    return cal, messages


def _close(a, b):
    return np.array_equal(np.isnan(a), np.isnan(b)) and np.allclose(
        np.nan_to_num(a), np.nan_to_num(b), atol=TOL, rtol=0
    )


@pytest.mark.parametrize("n_subjects", [5])
def test_bank_equals_one_tracker_per_subject_frame_for_frame(n_subjects):
    rng = np.random.default_rng(3)
    subjects = [_subject_streams(k, rng) for k in range(n_subjects)]
    sensors = subjects[0][0].sensors
    bank = SegmentTrackerBank(sensors, stale_after_s=STALE_S, capacity=2)  # grows while subjects are added
    trackers = {}
    ref_out: dict[int, list[SegmentBlock]] = {k: [] for k in range(n_subjects)}
    bank_out: dict[int, list[SegmentBlock]] = {k: [] for k in range(n_subjects)}
    horizon = max(msgs[-1][0] for _, msgs in subjects) + 1
    cursor = [0] * n_subjects
    for tick in range(0, horizon, 4):  # a pull every ~4 input frames, every subject's messages up to then
        for k, (cal, msgs) in enumerate(subjects):
            if k not in trackers and tick >= 8 * k:  # subjects join at different times
                trackers[k] = SegmentTracker(cal, stale_after_s=STALE_S)
                bank.add(k, cal)
            if k not in trackers:
                continue
            while cursor[k] < len(msgs) and msgs[cursor[k]][0] <= tick:
                _, name, t, q, cov, acc = msgs[cursor[k]]
                assert trackers[k].push(name, t, q, cov, acc) == bank.push(k, name, t, q, cov, acc)
                cursor[k] += 1
        got = bank.pull()
        for k, tr in trackers.items():
            blk = tr.pull()
            assert (blk is None) == (k not in got), f"subject {k} at tick {tick}"
            if blk is not None:
                ref_out[k].append(blk)
                bank_out[k].append(got[k])
    got = bank.pull(flush=True)
    for k, tr in trackers.items():
        blk = tr.pull(flush=True)
        if blk is not None:
            ref_out[k].append(blk)
            bank_out[k].append(got[k])
    kinds = set()
    for k in range(n_subjects):
        r, b = SegmentBlock.concatenate(ref_out[k]), SegmentBlock.concatenate(bank_out[k])
        assert r.n_frames > 1000
        assert np.array_equal(r.t_ns, b.t_ns) and np.all(np.diff(b.t_ns) > 0)  # once each, in order
        assert np.array_equal(r.stale, b.stale)
        assert _close(r.q_world_from_segment, b.q_world_from_segment)
        assert _close(r.sigma, b.sigma)
        assert _close(r.acc, b.acc)
        assert [e["kind"] for e in r.events] == [e["kind"] for e in b.events]
        for er, eb in zip(r.events, b.events, strict=True):
            assert er.get("t_ns") == eb.get("t_ns") and er.get("sensor") == eb.get("sensor")
            assert abs(er.get("angle_rad", 0.0) - eb.get("angle_rad", 0.0)) <= TOL
        kinds |= {e["kind"] for e in r.events}
        assert dict(trackers[k].dropped) == {s: n for (kk, s), n in bank.dropped.items() if kk == k}
        assert dict(trackers[k].ignored) == {s: n for (kk, s), n in bank.ignored.items() if kk == k}
        st_r, st_b = trackers[k].drift_state, bank.drift_state(k)
        assert _close(st_r.q_world_from_earth, st_b.q_world_from_earth)
        assert st_r.t_prev_ns == st_b.t_prev_ns and st_r.neutral_since_ns == st_b.neutral_since_ns
    # the streams exercised what they were built for
    assert kinds == {"drift_correction", "time_jump"}
    assert any(SegmentBlock.concatenate(ref_out[k]).stale.any() for k in range(n_subjects))


def test_a_calibration_of_other_sensors_is_refused_with_what_to_do():
    m, rec, subj = rest_walk_recording()
    a, b = window(m, "i_pose")
    cal = calibrate_static(rec.q_world_from_sensor[a:b], rec.sensors, t_ns=rec.t_ns[a:b], subject=subj)
    bank = SegmentTrackerBank(tuple(reversed(cal.sensors)))
    with pytest.raises(ValueError, match="calibrate the subject with these sensors"):
        bank.add("x", cal)
    with pytest.raises(KeyError, match="add"):
        bank.push("x", cal.sensors[0], [1], [[1.0, 0, 0, 0]])
