"""A fusion replica stopped (SIGTERM) and restarted while the hub streams: it resumes from its checkpoint and
the orientation stream goes on as if nothing happened; with a checkpoint too old it re-initialises and says so."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fusion_helpers import ORI, RATE, RAW, SUBJECT, start_fusion, start_pipeline, stream, walk_recording

from imocap.bus import keys
from imocap.bus.codec import Event
from imocap.core.fusion.flags import Flag
from imocap.core.fusion.metrics import error_angles
from imocap.core.fusion.run import run_filter
from services.ingest.config import DEFAULT_SENSORS as SENSORS

pytestmark = pytest.mark.integration

#: The walk's length, s. A stops after 4 s of hub time and B after 8 s (or once it has resumed, if later); C can
#: only show that it re-initialises while the hub still streams new samples (what B published already is not fused
#: again), so the hub streams until the test stops it, once C has fused a second of its own: at load 15 B's start
#: and resume (replaying the raw cache, sensor by sensor) took until 21 s of hub time, and a stream of a fixed 20 s
#: had ended before C started (C fused nothing). The hub loops the walk past its end.
SECONDS = 20.0

#: The most hub time streamed, s: a bound for a test that fails before it stops the hub.
MAX_STREAM_S = 180.0

#: How long a replica may take to reach each sensor, and the stream to reach a count: a replica first replays the
#: raw publishers' recovery caches (history for late joiners), which on a busy 2-core machine took more than 10 s
#: for the sixth sensor.
LOADED_S = 60


def _events(collector_):
    return [e for ms in collector_.snapshot().values() for e in ms]


def test_restarted_replica_resumes_exactly_and_an_old_checkpoint_is_reinitialised_with_a_reason(
    router, processes, collector, tmp_path
):
    rec = walk_recording(tmp_path / "walk.npz", SECONDS, seed=2)
    state = tmp_path / "state"
    raw = collector(keys.pattern("raw_bundle", subject=SUBJECT))
    ori = collector(keys.pattern("orientation_bundle", subject=SUBJECT))
    events = collector(keys.events(SUBJECT))
    first = start_fusion(processes, router, state, "fusion-a")
    hub, _ = start_pipeline(processes, router, tmp_path, tmp_path / "walk.npz", MAX_STREAM_S)

    # A runs ~4 s of hub time, then SIGTERM: it fuses what it received, saves every state, exits 0
    assert ori.wait(lambda c: c.n_samples() >= 6 * 4000, timeout=LOADED_S)
    assert first.terminate() == 0
    assert "fusion: stopped" in first.output
    assert len(list((state / "demo" / "s01").glob("*.ckpt"))) == 6
    # B starts at once: every sensor resumed from its checkpoint, the raw history of the gap replayed
    second = start_fusion(processes, router, state, "fusion-b")
    for s in SENSORS:
        second.wait_for(f"fusion: resumed {SUBJECT} {s} from the saved state of age", timeout=LOADED_S)
    assert ori.wait(lambda c: c.n_samples() >= 6 * 8000, timeout=LOADED_S)
    assert second.terminate() == 0
    # C with a limit of 0 s: every checkpoint is too old, so every sensor is re-initialised and says why
    third = start_fusion(processes, router, state, "fusion-c", "--resume-max-age", "0")
    for s in SENSORS:
        third.wait_for(rf"fusion: re-initialised {SUBJECT} {s} at 1000 Hz \(saved state too old", timeout=LOADED_S)
    by_b = ori.n_samples()
    assert ori.wait(lambda c: c.n_samples() >= by_b + 6 * 1000, timeout=LOADED_S), "C fused no second of its own"
    # the test ends the stream: every frame the hub wrote reaches the bus and is fused once
    assert hub.terminate() == 0
    n = int(json.loads(hub.wait_for(r"hub-sim: done (\{.*\})").group(1))["frames_written"])
    assert raw.wait(lambda c: c.n_samples() >= 6 * n, timeout=LOADED_S), f"raw {raw.n_samples()} of {6 * n}"
    assert ori.wait(lambda c: c.n_samples() >= 6 * n, timeout=LOADED_S), f"{ori.n_samples()} of {6 * n}"

    t0 = min(int(raw.messages[keys.imu_raw(SUBJECT, s)][0].t_ns[0]) for s in SENSORS)
    after = {}
    for s in SENSORS:
        k = keys.imu_orientation(SUBJECT, s)
        r = stream(raw.messages[keys.imu_raw(SUBJECT, s)], RAW)
        o = stream(ori.messages[k], ORI)
        # across both restarts: every raw sample fused exactly once (none lost, none twice), in order
        assert np.array_equal(o["t_ns"], r["t_ns"]), f"{s}: {o['t_ns'].shape[0]} orientations for {n} samples"
        sizes = np.array([len(m) for m in ori.messages[k]])
        who = np.repeat(np.array(ori.sent_by[k]), sizes)
        a, b, c = (np.flatnonzero(who == z) for z in dict.fromkeys(ori.sent_by[k]))
        assert len(set(ori.sent_by[k])) == 3 and a[-1] < b[0] and b[-1] < c[0], f"{s}: three replicas in turn"
        # A → B: resumed from the SIGTERM checkpoint, B continues bit for bit what one uninterrupted run gives
        whole = run_filter(r["acc"], r["gyr"], r["mag"], RATE, t_ns=r["t_ns"])
        upto_c = slice(0, c[0])
        assert np.array_equal(o["q_world_from_sensor"][upto_c], whole.q_world_from_sensor[upto_c]), s
        # …so the error right after the restart is that of the settled filter (first 0.5 s of B)
        idx = ((r["t_ns"] - t0) // 1_000_000) % rec.t_ns.shape[0]  # hub frame i plays sample i (looping)
        err = error_angles(o["q_world_from_sensor"], rec.q_world_from_sensor[idx, rec.sensors.index(s)])["total"]
        after[s] = float(np.degrees(np.median(err[b[0] : b[0] + 500])))
        # B → C: a fresh filter from C's first sample on, converging again (its flags say so)
        fresh = run_filter(r["acc"][c], r["gyr"][c], r["mag"][c], RATE, t_ns=r["t_ns"][c])
        assert np.array_equal(o["q_world_from_sensor"][c], fresh.q_world_from_sensor), f"{s}: C is not a fresh start"
        assert o["flags"][c[0]] & Flag.CONVERGING

    # The error bound is the filter's (B equals the uninterrupted run above); pooled over the sensors, as the
    # core EKF#2 has excursions of tens of degrees on a lower leg at some instants of this walk.
    print("median total error in the 0.5 s after the restart, degrees:", {s: round(v, 2) for s, v in after.items()})
    assert float(np.median(list(after.values()))) < 3.0, after

    assert events.wait(lambda e: len(_events(e)) >= 18, timeout=5)
    labels = [(e.sensor, e.labels["fusion"], e.labels["reason"]) for e in _events(events)]
    for s in SENSORS:
        acts = [a for x, a, _ in labels if x == s]
        assert acts == ["initialised", "resumed", "reinitialised"], f"{s}: {acts}"
    assert all("too old" in why for _, a, why in labels if a == "reinitialised")
    kinds = {"initialised": Event.FILTER_INITIALISED, "resumed": Event.FILTER_RESUMED}
    fusion_events = [e for e in _events(events) if e.labels.get("fusion")]  # ingest events have no such label
    got = [(e.labels["fusion"], e.kind) for e in fusion_events]
    assert all(k == kinds.get(a, Event.FILTER_REINITIALISED) for a, k in got), sorted(set(got))
