"""The service lifecycle on a real process: wait for a late router, token, 1 Hz status, clean SIGTERM;
and a bad configuration stops start-up with a message that says what to fix."""

from __future__ import annotations

import signal
import time

import pytest

from imocap.bus import codec, keys

pytestmark = pytest.mark.integration


def test_ingest_waits_for_a_late_router_then_shows_token_and_status_and_stops_cleanly_on_sigterm(
    processes, make_router, port_number, tmp_path, recording_file
):
    ep = f"tcp/127.0.0.1:{port_number}"
    pty = tmp_path / "hub"
    hub = processes.start("hub-sim", "hub-sim", "--recording", recording_file(), "--pty", str(pty), "--rate", "200")
    hub.wait_for("hub-sim:")
    ing = processes.start("ingest", "ingest", "--port", str(pty), "--router", ep, "--instance", "t1")
    ing.wait_for(r"no router at .* yet .*imocap router", timeout=20)
    time.sleep(1.0)
    assert ing.proc.poll() is None, "a client must keep retrying, not die, while the router is down"
    make_router(port_number)
    ing.wait_for("ingest: publishing", timeout=20)

    from imocap.bus.config import BusConfig
    from imocap.bus.session import open_session

    s = open_session(BusConfig(connect=(ep,), open_timeout_s=10), who="test")
    try:
        statuses = []
        s.declare_subscriber(keys.status("ingest", "t1"), lambda smp: statuses.append(smp.payload.to_bytes()))
        alive = [
            str(r.ok.key_expr) for r in s.liveliness().get(keys.pattern("alive", service="ingest"), timeout=2) if r.ok
        ]
        assert alive == [keys.alive("ingest", "t1")]
        time.sleep(3.2)
        assert 2 <= len(statuses) <= 5, f"{len(statuses)} status messages in 3.2 s, expected about 1 Hz"
        st = codec.decode_status(statuses[-1])
        assert st.state in (codec.Status.RUNNING, codec.Status.DEGRADED) and st.counters["frames"] > 0
        assert st.counters["crc_errors"] == 0 and st.rates["samples_published"] > 0
        t0 = time.monotonic()
        ing.proc.send_signal(signal.SIGTERM)
        assert ing.wait(timeout=5) == 0 and time.monotonic() - t0 < 3.0
        time.sleep(0.3)
        assert not [r for r in s.liveliness().get(keys.pattern("alive", service="ingest"), timeout=1) if r.ok]
    finally:
        s.close()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--port", "/dev/does-not-exist"], "does not exist"),
        (["--port", "bogus://x"], "unknown scheme"),
        (["--port", "socket://127.0.0.1:1", "--subject", "demo"], "two chunks"),
        (["--port", "socket://127.0.0.1:1", "--nodes", "1=left wrist"], "bad sensor name"),
        (["--port", "socket://127.0.0.1:1", "--part", "bmi160"], "unknown part model"),
        (["--port", "socket://127.0.0.1:1", "--nodes", "300=head"], "out of range"),
        (["--port", "socket://127.0.0.1:1", "--calibration", "/nope.json"], "no file"),
    ],
)
def test_a_bad_configuration_stops_start_up_with_what_to_fix(processes, router, args, message):
    ing = processes.start("ingest", "ingest", "--router", router.endpoint, *args)
    assert ing.wait(timeout=20) == 2
    assert message in ing.output and "Traceback" not in ing.output


def test_a_node_the_configuration_does_not_know_stops_start_up(processes, router, tmp_path, recording_file):
    pty = tmp_path / "hub"
    hub = processes.hub_sim(recording_file(), ("--pty", str(pty)), 100.0, "--nodes", "7")
    hub.wait_for("waiting for START")
    ing = processes.start("ingest", "ingest", "--port", str(pty), "--router", router.endpoint)
    assert ing.wait(timeout=20) == 2
    assert "node 7 in hub frames is not in" in ing.output and 'add it under "nodes"' in ing.output


def test_health_exits_0_for_a_live_service_and_2_for_a_missing_one(processes, router):
    ok = processes.start("health", "health", "router", "--router", router.endpoint)
    assert ok.wait(timeout=20) == 0 and "imocap/alive/router/" in ok.output
    missing = processes.start("health", "health", "ingest", "--router", router.endpoint, "--timeout", "1")
    assert missing.wait(timeout=20) == 2 and "no live ingest" in missing.output
