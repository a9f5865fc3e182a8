"""The dashboard says what is down instead of freezing: no router at start, a router that comes and goes, a clean
stop, a port that is taken. A real ``imocap dashboard`` and ``imocap router``; the page's WebSocket read with
``websockets``."""

from __future__ import annotations

import json
import time
import urllib.error
import urllib.request

import pytest
from conftest import free_port
from websockets.sync.client import connect

pytestmark = pytest.mark.integration


def overview(url: str, timeout: float = 5.0) -> dict:
    """The next overview message the server sends to a new browser."""
    with connect(url.replace("http", "ws") + "ws", open_timeout=timeout) as ws:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = json.loads(ws.recv(timeout=timeout))
            if msg["type"] == "overview":
                return msg
    raise AssertionError("no overview message")


def wait_routers(url: str, want, timeout: float) -> dict:
    deadline = time.monotonic() + timeout
    while True:
        ov = overview(url)
        if want(ov["bus"]["routers"]) or time.monotonic() > deadline:
            return ov
        time.sleep(0.5)


def test_bus_down_then_up_then_down_is_shown_and_a_stop_is_clean(processes):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    listen = f"127.0.0.1:{free_port()}"
    dash = processes.start("dashboard", "dashboard", "--router", endpoint, "--listen", listen)
    url = dash.wait_for(r"dashboard: serving (http://\S+/)", timeout=60).group(1)
    assert overview(url)["bus"]["routers"] == 0  # served while no router exists
    with pytest.raises(urllib.error.HTTPError) as e:
        urllib.request.urlopen(f"{url}api/sessions?subject=demo/s01", timeout=10)
    assert e.value.code == 503 and "not connected to the bus" in json.loads(e.value.read())["error"]

    router = processes.start("router", "router", "--listen", endpoint)
    router.wait_for(r"\(ready\)", timeout=30)
    dash.wait_for("dashboard: on the bus", timeout=30)
    assert wait_routers(url, lambda n: n > 0, 20)["bus"]["routers"] == 1
    services = {s["service"] for s in overview(url)["services"]}
    assert {"router", "dashboard"} <= services  # liveliness tokens, its own included
    port = listen.rsplit(":", 1)[1]
    second = processes.start("second", "dashboard", "--listen", f"0.0.0.0:{port}", "--router", endpoint)
    assert second.wait(timeout=60) == 2  # the port is taken: said, with the way out
    assert "not loopback" in second.output and f"cannot listen on 0.0.0.0:{port}" in second.output

    assert router.terminate(timeout=10) == 0
    assert wait_routers(url, lambda n: n == 0, 30)["bus"]["routers"] == 0  # said, not frozen
    assert dash.terminate(timeout=15) == 0
    assert "dashboard: stopped (SIGTERM)" in dash.output
