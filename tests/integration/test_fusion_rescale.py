"""Scaling fusion from 1 replica to 2 (the StatefulSet of deploy/k8s going from replicas 1 to 2): the set is stopped
(SIGTERM: every state saved), the new set starts with n = 2, and the sensors are split again by their hash. Every
raw sample is fused exactly once across the change, each sensor by the replica its hash names, and each resumes
from its checkpoint — the moved ones too: the stream is bit for bit that of one uninterrupted filter."""

from __future__ import annotations

import numpy as np
import pytest
from fusion_helpers import ORI, RATE, RAW, SUBJECT, start_fusion, start_pipeline, stream, walk_recording

from imocap.bus import keys
from imocap.core.fusion.run import run_filter
from imocap.core.fusion.sharding import shard_of
from services.ingest.config import DEFAULT_SENSORS as SENSORS

#: slow: 50-85 s wall at load 10-17 on the 2-core machine (most of it the new replicas replaying the raw caches)
pytestmark = [pytest.mark.integration, pytest.mark.slow]

SECONDS = 5.0
#: A replica first replays the raw publishers' caches; on a busy 2-core machine that took > 10 s (test_fusion_restart).
LOADED_S = 60


def test_going_from_one_to_two_replicas_resplits_the_sensors_and_resumes_each_exactly(
    router, processes, collector, tmp_path
):
    walk_recording(tmp_path / "walk.npz", SECONDS, seed=3)
    state = tmp_path / "state"  # the shared volume of the StatefulSet
    raw = collector(keys.pattern("raw_bundle", subject=SUBJECT))
    ori = collector(keys.pattern("orientation_bundle", subject=SUBJECT))
    one = start_fusion(processes, router, state, "fusion-1of1", "--shard", "0/1", "--instance", "one")
    hub, _ = start_pipeline(processes, router, tmp_path, tmp_path / "walk.npz", SECONDS)
    assert ori.wait(lambda c: c.n_samples() >= 6 * 1500, timeout=30)
    assert one.terminate() == 0 and len(list((state / "demo" / "s01").glob("*.ckpt"))) == 6

    # the new set, n = 2 (in Kubernetes: IMOCAP_FUSION_SHARD=ordinal/2 with replicas 2)
    two = [start_fusion(processes, router, state, f"fusion-{i}of2", "--shard", f"{i}/2") for i in range(2)]
    owner = {s: shard_of(SUBJECT, s, 2) for s in SENSORS}
    assert set(owner.values()) == {0, 1}, "six sensors should land on both replicas"
    for s in SENSORS:
        two[owner[s]].wait_for(f"fusion: resumed {SUBJECT} {s} from the saved state of age", timeout=LOADED_S)
        assert f"{SUBJECT} {s} " not in two[1 - owner[s]].output, f"{s} handled by both replicas"
    assert hub.wait(timeout=SECONDS + 30) == 0
    n = int(SECONDS * RATE)
    assert raw.wait(lambda c: c.n_samples() >= 6 * n, timeout=30)
    assert ori.wait(lambda c: c.n_samples() >= 6 * n, timeout=LOADED_S), f"{ori.n_samples()} of {6 * n}"

    for s in SENSORS:
        k = keys.imu_orientation(SUBJECT, s)
        r = stream(raw.messages[keys.imu_raw(SUBJECT, s)], RAW)
        o = stream(ori.messages[k], ORI)
        assert np.array_equal(o["t_ns"], r["t_ns"]), f"{s}: {o['t_ns'].shape[0]} orientations for {n} samples"
        assert len(set(ori.sent_by[k])) == 2, f"{s}: published by one replica before and one after the change"
        whole = run_filter(r["acc"], r["gyr"], r["mag"], RATE, t_ns=r["t_ns"])
        assert np.array_equal(o["q_world_from_sensor"], whole.q_world_from_sensor), f"{s}: not resumed exactly"
        assert np.array_equal(o["cov"], whole.cov), s
