"""Raw data survives a router crash: kill -9 the router mid-stream, restart it on the same port, and the
subscriber still gets every sample once (advanced publisher cache + heartbeat recovery)."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from imocap.bus import keys
from services.ingest.config import DEFAULT_SENSORS as SENSORS

pytestmark = pytest.mark.integration

SUBJECT = "demo/s01"


def test_every_sample_arrives_once_across_a_router_kill(processes, make_router, port_number, tmp_path, recording_file):
    r1 = make_router(port_number)
    ep = r1.endpoint
    from imocap.bus.config import BusConfig
    from imocap.bus.lossless import declare_lossless_subscriber
    from imocap.bus.session import open_session

    s = open_session(BusConfig(connect=(ep,), open_timeout_s=10), who="test")
    seqs: dict[str, list] = {k: [] for k in SENSORS}

    def on(smp):
        from imocap.bus import codec

        for m in codec.decode_imu_bundle(smp.payload.to_bytes()):
            seqs[m.sensor].extend(m.seq.tolist())

    try:
        misses = []
        raw = keys.pattern("raw_bundle", subject=SUBJECT)
        declare_lossless_subscriber(s, raw, on, on_miss=lambda m: misses.append(m.nb))
        pty, report = tmp_path / "hub", tmp_path / "report.json"
        hub = processes.hub_sim(recording_file(rate_hz=500.0), ("--pty", str(pty)), 500.0, seconds=6, report=report)
        hub.wait_for("waiting for START")
        ing = processes.start("ingest", "ingest", "--port", str(pty), "--router", ep)
        ing.wait_for("ingest: publishing")
        time.sleep(2.0)
        r1.proc.proc.kill()
        r1.proc.wait(5)
        time.sleep(1.0)
        make_router(port_number)
        assert hub.wait(timeout=30) == 0
        assert json.loads(report.read_text())["frames_written"] == 3000
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and sum(len(v) for v in seqs.values()) < 6 * 3000:
            time.sleep(0.1)
        for sensor, got in seqs.items():
            got = np.array(sorted(got))
            missing = sorted(set(range(int(got[0]), int(got[0]) + 3000)) - set(got.tolist()))[:5]
            assert got.shape[0] == 3000, f"{sensor}: {got.shape[0]} of 3000, missing {missing}, misses {misses}"
            assert np.array_equal(got, np.arange(got[0], got[0] + 3000))
    finally:
        s.close()
