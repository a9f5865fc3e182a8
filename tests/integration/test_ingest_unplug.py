"""Unplug and replug the hub port mid-stream: the ingest reopens with back-off and loses only what was
sent while nobody could read it (hub-sim counts those frames)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from imocap.bus import keys
from services.ingest.config import DEFAULT_SENSORS as SENSORS

pytestmark = pytest.mark.integration

SUBJECT = "demo/s01"


def _run_unplug(router, processes, collector, tmp_path, recording_file, port_args, ingest_port):
    rec = recording_file(seconds=2.0, rate_hz=500.0)
    report = tmp_path / "report.json"
    got = collector(keys.pattern("raw_bundle", subject=SUBJECT))
    events = collector(keys.events(SUBJECT), lossless=False)
    hub = processes.hub_sim(rec, port_args, 500.0, "--unplug", "2:1.5", seconds=6, report=report)
    m = hub.wait_for(r"→ (\S+) ")
    port = ingest_port(m.group(1))
    ing = processes.start("ingest", "ingest", "--port", port, "--router", router.endpoint, "--subject", SUBJECT)
    ing.wait_for("ingest: publishing")
    assert hub.wait(timeout=40) == 0
    rep = json.loads(report.read_text())
    assert rep["unplugs"] == 1 and rep["frames_dropped_unplugged"] == 750  # 1.5 s at 500 Hz
    delivered = rep["frames_written"]
    lost = rep["frames_dropped_unplugged"] + rep["frames_dropped_no_reader"]
    assert delivered + lost == 3000
    got.wait(lambda c: c.n_samples() >= 6 * delivered, timeout=15)
    msgs = got.snapshot()
    for s in SENSORS:
        seq = np.concatenate([m.seq for m in msgs[keys.imu_raw(SUBJECT, s)]]).astype(np.int64)
        assert seq.shape[0] == delivered, f"{s}: got {seq.shape[0]} samples, hub-sim delivered {delivered}"
        assert np.unique(seq).shape[0] == seq.shape[0] and np.all(np.diff(seq) > 0)
        gaps = np.diff(seq) - 1
        assert gaps.sum() == lost, f"{s}: {gaps.sum()} samples missing in the sequence, hub-sim lost {lost}"
        assert (gaps > 0).sum() <= 2, "the loss is one outage (plus frames written before the reader came back)"
    assert got.n_samples() == 6 * delivered
    ing.wait_for(r"reopening with back-off", timeout=5)
    kinds = [e.Kind.Name(e.kind) for ms in events.snapshot().values() for e in ms]
    assert "PORT_LOST" in kinds and "PORT_RESTORED" in kinds


def test_ingest_survives_a_tcp_hub_unplugged_for_1_5_s(router, processes, collector, tmp_path, recording_file):
    port = _free()
    _run_unplug(router, processes, collector, tmp_path, recording_file, ["--tcp", f"127.0.0.1:{port}"], lambda p: p)


def test_ingest_survives_a_pty_hub_unplugged_for_1_5_s(router, processes, collector, tmp_path, recording_file):
    link = tmp_path / "hub"
    _run_unplug(router, processes, collector, tmp_path, recording_file, ["--pty", str(link)], lambda p: str(link))


def _free() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
