"""The README's demo, end to end: hub-sim → ingest → fusion → anatomy → pose, and the user's view of it,
``imocap echo 'mocap/**/pose'`` printing live poses with σ. A demo that cannot start says why and exits non-zero;
one that plays a recording for ``seconds`` says how to watch it and stops by itself.
"""

from __future__ import annotations

import io
import re
import time

import pytest
from conftest import free_port

from imocap.bus import codec, keys

pytestmark = pytest.mark.integration


def test_demo_streams_live_poses_with_sigma_that_echo_shows(processes, tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    demo = processes.start("demo", "demo", "--seconds", "120", "--router", endpoint, "--workdir", str(tmp_path))
    demo.wait_for("demo: running", timeout=240)
    echo = processes.start("echo", "echo", "mocap/**/pose", "--router", endpoint, "-n", "30", "--seconds", "90")
    assert echo.wait(timeout=100) == 0, echo.output
    lines = [ln for ln in echo.output.splitlines() if "PoseFrame" in ln]
    assert len(lines) == 30, echo.output
    # every line carries joints with angle ± sigma, and sigma is a real number of degrees, not 0 everywhere
    sigmas = [int(s) for ln in lines for s in re.findall(r"°±(\d+)°", ln)]
    assert len(sigmas) == 30 * 6 and max(sigmas) > 0, lines[:3]
    # the stream starts with ingest, after anatomy: the I-pose the subject starts with is the calibration, at once
    assert "calibration accepted" in demo.output and "calibration refused" not in demo.output, demo.output
    assert demo.terminate(timeout=60) == 0  # stops its six processes in turn; fusion saves its states
    assert "demo: stopped" in demo.output


def test_a_demo_that_cannot_start_says_why_and_exits_nonzero(processes, tmp_path):
    demo = processes.start("demo", "demo", "--seconds", "5", "--motion", "moonwalk", "--workdir", str(tmp_path))
    assert demo.wait(timeout=120) != 0
    assert "demo: hub-sim exited with status 2 before it was ready" in demo.output
    assert "unknown motion 'moonwalk'" in demo.output


def test_a_demo_of_a_recording_says_how_to_watch_and_stops_by_itself(router, bus_session, recording_file, tmp_path):
    """The demo's source alone (hub-sim playing a recording, ingest) on the test's router: the whole pipeline is
    the first test's. Every sensor's raw stream reaches the bus, the demo says how to watch, and it stops by itself
    after ``seconds``, stopping its processes."""
    from imocap.cli.demo import DemoContext, hubsim_spec, ingest_spec, run_demo

    ctx = DemoContext(tmp_path / "demo", router.endpoint, recording=recording_file())
    ctx.workdir.mkdir()
    seen: set[str] = set()

    def on_raw(smp) -> None:
        seen.update(b.sensor for b in codec.decode_imu_bundle(smp.payload.to_bytes()))

    sub = bus_session.declare_subscriber(keys.pattern("raw_bundle"), on_raw)
    out = io.StringIO()
    t0 = time.monotonic()
    assert run_demo(ctx, seconds=3.0, pipeline=[hubsim_spec, ingest_spec], out=out) == 0, out.getvalue()
    took = time.monotonic() - t0
    sub.undeclare()
    text = out.getvalue()
    assert len(seen) == 6, sorted(seen)
    assert f"echo 'mocap/**' --router {router.endpoint}" in text and "demo: stopping in 3 s" in text, text
    assert text.rstrip().endswith("demo: stopped") and took >= 3.0, text
