"""Two fusion replicas behind router, hub-sim (pty) and ingest: six sensors split, every sample fused once.

The same run checks the live result against the offline path (``run_filter`` on the very raw
samples the bus carried: bit-identical, batching changes nothing) and against the recording's
truth with the offline metric (imocap.core.fusion.metrics).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from fusion_helpers import ORI, RATE, RAW, SUBJECT, start_pipeline, stream, walk_recording

from imocap.bus import keys
from imocap.core.fusion.metrics import error_angles
from imocap.core.fusion.params import Ekf2Params
from imocap.core.fusion.run import run_filter
from imocap.core.fusion.sharding import shard_of
from services.ingest.config import DEFAULT_SENSORS as SENSORS

pytestmark = pytest.mark.integration

SECONDS = 10.0


@pytest.mark.parametrize("correction_rate_hz", [0.0, 50.0], ids=["every-sample", "throughput-50Hz"])
def test_two_replicas_split_six_sensors_and_fuse_every_raw_sample_exactly_once(
    router, processes, collector, tmp_path, correction_rate_hz
):
    rec = walk_recording(tmp_path / "walk.npz", SECONDS, seed=0)
    params = Ekf2Params(correction_rate_hz=correction_rate_hz)  # throughput mode: windows of 20 samples at 1 kHz
    params_file = tmp_path / "params.json"
    params_file.write_text(json.dumps({"correction_rate_hz": correction_rate_hz}))
    raw = collector(keys.pattern("raw_bundle", subject=SUBJECT))
    ori = collector(keys.pattern("orientation_bundle", subject=SUBJECT))
    status = collector(keys.pattern("status", service="fusion"), lossless=False)
    reps = []
    for i in range(2):
        p = processes.start(
            f"fusion-{i}",
            "fusion",
            "serve",
            "--shard",
            f"{i}/2",
            "--instance",
            f"shard{i}",
            "--router",
            router.endpoint,
            "--state-dir",
            str(tmp_path / "state"),
            "--params",
            str(params_file),
        )
        reps.append(p)
    for i, p in enumerate(reps):
        p.wait_for(f"fusion: shard {i}/2")
    hub, _ = start_pipeline(processes, router, tmp_path, tmp_path / "walk.npz", SECONDS)
    assert hub.wait(timeout=SECONDS + 30) == 0
    n = int(SECONDS * RATE)
    assert raw.wait(lambda c: c.n_samples() >= 6 * n, timeout=20), f"raw {raw.n_samples()} of {6 * n}"
    assert ori.wait(lambda c: c.n_samples() >= 6 * n, timeout=20), f"orientations {ori.n_samples()} of {6 * n}"

    # every raw sample → exactly one orientation sample, same hub time, and no orientation without a raw one
    assert sorted(ori.messages) == sorted(keys.imu_orientation(SUBJECT, s) for s in SENSORS)
    t0 = min(int(raw.messages[keys.imu_raw(SUBJECT, s)][0].t_ns[0]) for s in SENSORS)
    owners = {}
    med = {}
    for s in SENSORS:
        r = stream(raw.messages[keys.imu_raw(SUBJECT, s)], RAW)
        o = stream(ori.messages[keys.imu_orientation(SUBJECT, s)], ORI)
        assert r["t_ns"].shape[0] == n and np.all(np.diff(r["t_ns"]) == 1_000_000), f"{s}: raw stream not whole"
        # the hub simulator's realistic rates: the field at 500 Hz, every other frame (absent: NaN after ingest)
        assert np.count_nonzero(np.isfinite(r["mag"]).all(axis=-1)) == n // 2, f"{s}: field not at half rate"
        assert np.array_equal(o["t_ns"], r["t_ns"]), f"{s}: orientation times differ from raw times"
        # one replica per sensor: all of a sensor's orientation messages come from one zenoh session
        assert len(ori.sources[keys.imu_orientation(SUBJECT, s)]) == 1, f"{s} published by two replicas"
        owners[s] = next(iter(ori.sources[keys.imu_orientation(SUBJECT, s)]))
        # live = offline on the same samples, bit for bit (batching across sensors changes nothing)
        off = run_filter(r["acc"], r["gyr"], r["mag"], RATE, t_ns=r["t_ns"], params=params)
        assert np.array_equal(o["q_world_from_sensor"], off.q_world_from_sensor), f"{s}: live ≠ offline"
        assert np.array_equal(o["cov"], off.cov) and np.array_equal(o["flags"], off.flags.astype(np.uint32))
        # against the truth: hub frame i plays recording sample i (same rate); settled after 3 s
        idx = (r["t_ns"] - t0) // 1_000_000
        err = error_angles(o["q_world_from_sensor"], rec.q_world_from_sensor[idx, rec.sensors.index(s)])["total"]
        med[s] = float(np.degrees(np.median(err[idx >= 3000])))
    assert len(set(owners.values())) == 2, "both replicas should own sensors (six sensors, hash split)"

    # the shard each sensor went to is the one its hash names, seen in the replicas' own status counters
    def per_replica(c):
        last = {}
        for ms in c.snapshot().values():
            for m in ms:
                last[m.instance] = m
        return {
            inst: {k.split(".")[1].split("/")[-1]: v for k, v in st.counters.items() if k.startswith("sensor.")}
            for inst, st in last.items()
        }

    def complete(c):
        pr = per_replica(c)
        return len(pr) == 2 and sum(sum(d.values()) for d in pr.values()) == 6 * n

    assert status.wait(complete, timeout=5), per_replica(status)
    pr = per_replica(status)
    for i in range(2):
        mine = {s for s in SENSORS if shard_of(SUBJECT, s, 2) == i}
        assert set(pr[f"shard{i}"]) == mine and all(v == n for v in pr[f"shard{i}"].values()), pr
    # Accuracy, with the offline metric: median total error after settling. The bound belongs to the filter, not
    # the service (live = offline above, so this is the core EKF#2 on these signals); VQF 9D reaches 0.8–1.7° per
    # sensor on the ideal signals of a walk like this. Every sensor under 4°, their median under 2°. Deterministic:
    # same recording, same hub counts, same filter (measured 1.0–2.8° per sensor, median 1.1°, with the field at
    # 500 Hz as here; 1.0–2.9° when it was fed at the full 1 kHz).
    print("median total error after 3 s, degrees:", {s: round(v, 2) for s, v in med.items()})
    assert max(med.values()) < 4.0 and float(np.median(list(med.values()))) < 2.0, med
