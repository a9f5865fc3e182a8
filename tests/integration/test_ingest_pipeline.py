"""Router, hub-sim (on a real pty) and ingest as separate processes; a subscriber counts every sample."""

from __future__ import annotations

import json

import numpy as np
import pytest

from imocap.bus import keys
from imocap.core.hub.parts import part_model
from imocap.core.recording import Recording
from services.ingest.config import DEFAULT_SENSORS as SENSORS

pytestmark = pytest.mark.integration

SUBJECT = "demo/s01"


def _seqs(messages) -> np.ndarray:
    return np.concatenate([m.seq for m in messages]).astype(np.int64) if messages else np.zeros(0, np.int64)


def test_every_sample_of_6_nodes_at_1khz_for_10s_arrives_exactly_once(
    router, processes, collector, tmp_path, recording_file
):
    rec_path = recording_file(seconds=2.0, rate_hz=1000.0)
    pty = tmp_path / "hub"
    report = tmp_path / "report.json"
    got = collector(keys.pattern("raw_bundle", subject=SUBJECT))
    hub = processes.hub_sim(rec_path, ("--pty", str(pty)), 1000.0, seconds=10, report=report)
    hub.wait_for("waiting for START")
    ing = processes.start("ingest", "ingest", "--port", str(pty), "--router", router.endpoint, "--subject", SUBJECT)
    ing.wait_for("ingest: publishing")
    assert hub.wait(timeout=40) == 0
    rep = json.loads(report.read_text())
    assert rep["frames_written"] == 10_000 and rep["frames_dropped_no_reader"] == 0
    expected = 6 * 10_000
    got.wait(lambda c: c.n_samples() >= expected, timeout=20)
    msgs = got.snapshot()
    assert sorted(msgs) == sorted(keys.imu_raw(SUBJECT, s) for s in SENSORS)
    for key, ms in msgs.items():
        seq = _seqs(ms)
        assert seq.shape[0] == 10_000, f"{key}: {seq.shape[0]} samples, expected 10000"
        assert np.array_equal(seq, np.arange(seq[0], seq[0] + 10_000)), f"{key}: samples lost, duplicated or reordered"
        t = np.concatenate([m.t_ns for m in ms])
        assert np.all(np.diff(t) == 1_000_000), f"{key}: hub time steps are not exactly 1 ms"
        sizes = np.array([len(m) for m in ms])
        assert np.mean(sizes == 10) > 0.9, "batches of 10 samples (a partial one leaves after 20 ms)"
    assert got.n_samples() == expected and not got.errors and got.misses == 0
    # values: the recording scaled by the part's LSB, back within half an LSB
    rec = Recording.load(rec_path)
    part = part_model("icm20602_mmc3416")
    first = msgs[keys.imu_raw(SUBJECT, "left_wrist")][0]
    np.testing.assert_allclose(first.acc, rec.acc[:10, 0], atol=part.acc_lsb / 2 + 1e-12)
    np.testing.assert_allclose(first.gyr, rec.gyr[:10, 0], atol=part.gyr_lsb / 2 + 1e-12)
    assert np.all(np.isnan(first.mag[1::2])) and np.allclose(first.mag[::2], rec.mag[:10:2, 0], atol=part.mag_lsb)
