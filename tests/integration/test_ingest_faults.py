"""hub-sim with corrupted bytes, a node dropping out and a clock jump: ingest delivers every intact
frame's samples, reports the silent node, keeps hub time increasing; echo end to end (the demo: test_demo.py)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from imocap.bus import codec, keys

pytestmark = pytest.mark.integration

SUBJECT = "demo/s01"
ROOT = Path(__file__).resolve().parents[2]


def test_corruption_dropout_and_clock_jump_lose_only_damaged_frames(
    router, processes, collector, tmp_path, recording_file
):
    pty = tmp_path / "hub"
    report = tmp_path / "report.json"
    got = collector(keys.pattern("raw_bundle", subject=SUBJECT))
    events = collector(keys.events(SUBJECT), lossless=False)
    hub = processes.hub_sim(
        recording_file(rate_hz=500.0),
        ("--pty", str(pty)),
        500.0,
        "--flip-rate",
        "0.01",
        "--drop-rate",
        "0.01",
        "--garbage-rate",
        "0.02",
        "--truncate-rate",
        "0.005",
        "--dropout",
        "3:1.5:1.5",
        "--clock-jump",
        "3.5:-0.4",
        "--seed",
        "4",
        seconds=5,
        report=report,
    )
    hub.wait_for("waiting for START")
    ing = processes.start("ingest", "ingest", "--port", str(pty), "--router", router.endpoint)
    ing.wait_for("ingest: publishing")
    assert hub.wait(timeout=30) == 0
    rep = json.loads(report.read_text())
    assert rep["faults"]["damaged"] > 20 and rep["frames_dropped_no_reader"] == 0
    want = {int(k): v for k, v in rep["records_intact_written"].items()}
    assert want[3] < want[1]  # node 3 dropped out for 1.5 s
    got.wait(lambda c: c.n_samples() >= sum(want.values()), timeout=15)
    msgs = got.snapshot()
    names = dict(
        zip(
            range(1, 7),
            ("left_wrist", "right_wrist", "left_lower_leg", "right_lower_leg", "head", "pelvis"),
            strict=True,
        )
    )
    for nid, sensor in names.items():
        ms = msgs[keys.imu_raw(SUBJECT, sensor)]
        seq = np.concatenate([m.seq for m in ms]).astype(np.int64)
        t = np.concatenate([m.t_ns for m in ms])
        assert seq.shape[0] == want[nid], f"{sensor}: {seq.shape[0]} samples, {want[nid]} intact records written"
        assert np.all(np.diff(seq) > 0) and np.all(np.diff(t) > 0)
    kinds = [(codec.Event.Kind.Name(e.kind), e.sensor) for ms in events.snapshot().values() for e in ms]
    assert ("SENSOR_LOST", "left_lower_leg") in kinds and ("SENSOR_RECOVERED", "left_lower_leg") in kinds


def test_echo_prints_decoded_messages(router, processes, tmp_path, recording_file):
    pty = tmp_path / "hub"
    hub = processes.hub_sim(recording_file(), ("--pty", str(pty)), 200.0)
    hub.wait_for("waiting for START")
    echo = processes.start("echo", "echo", "mocap/**", "--count", "5", "--router", router.endpoint)
    one = processes.start(
        "echo-one", "echo", "mocap/demo/s01/imu/head/raw", "--count", "3", "--router", router.endpoint
    )
    echo.wait_for("echo: listening")
    one.wait_for("echo: listening")
    processes.start("ingest", "ingest", "--port", str(pty), "--router", router.endpoint).wait_for("publishing")
    assert echo.wait(timeout=20) == 0 and one.wait(timeout=20) == 0
    lines = [ln for ln in echo.output.splitlines() if "ImuBundle" in ln]
    assert len(lines) == 5 and "mocap/demo/s01/imu/raw  ImuBundle" in lines[0] and "acc=(" in lines[0]
    # one sensor's key still shows that sensor, out of the subject's bundles
    heads = [ln for ln in one.output.splitlines() if "ImuBatch" in ln]
    assert len(heads) == 3 and all(ln.startswith("mocap/demo/s01/imu/head/raw  ImuBatch T=") for ln in heads), heads


@pytest.mark.skipif(shutil.which("docker-compose") is None, reason="docker-compose is not installed")
def test_compose_file_is_valid():
    r = subprocess.run(
        ["docker-compose", "-f", str(ROOT / "compose.yaml"), "config", "-q"], capture_output=True, text=True, cwd=ROOT
    )
    assert r.returncode == 0, r.stderr
