"""Pose published → drawn in the browser: the dashboard's latency, p50/p99 (issue #21).

Starts ``imocap router`` and ``imocap dashboard`` as processes, opens the page in headless chromium (Playwright,
Debian's /usr/bin/chromium), and publishes PoseFrames of a moving body on ``mocap/bench/p01/pose`` at ``--rate``
Hz from this process, noting the wall clock just before each put. The page notes the wall clock
(``performance.timeOrigin + performance.now()``) just after it rendered a pose (window.imocapStats.drawn); both
clocks are this host's. A pose replaced by a newer one before the next animation frame is never drawn: the share
drawn is printed beside the latency.

    .venv/bin/python bench/dashboard_latency.py --seconds 30

Prints p50/p90/p99/max of published → drawn (ms), and of published → decoded by the dashboard's bus callback
(``bridge_ms`` of the page's message) and → received by the page (its WebSocket message; the rest is the wait
for the next animation frame and the render), frames published/drawn, and the CPU
seconds of the dashboard and the browser over the window (from /proc), with the load average.
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import time

import numpy as np

from imocap.bus import keys
from imocap.bus.codec import Pose, encode_pose
from imocap.bus.config import bus_config
from imocap.bus.session import open_session
from imocap.cli._proc import command_argv, stop_process

SUBJECT = "bench/p01"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cpu_s(pids: list[int]) -> float:
    """User + system CPU seconds of processes and their children's threads, from /proc (0 for gone ones)."""
    total = 0.0
    tick = os.sysconf("SC_CLK_TCK")
    for pid in pids:
        try:
            f = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
            total += (int(f[11]) + int(f[12])) / tick
        except (OSError, IndexError):
            pass
    return total


def browser_pids() -> list[int]:
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                if open(f"/proc/{d}/comm").read().strip() in ("chromium", "chrome", "headless_shell"):
                    out.append(int(d))
            except OSError:
                pass
    return out


def start(name: str, *args: str, ready: str, timeout: float = 60.0) -> subprocess.Popen:
    p = subprocess.Popen(
        command_argv(*args), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True
    )
    t0 = time.monotonic()
    for line in p.stdout:
        if ready in line:
            return p
        if time.monotonic() - t0 > timeout:
            break
    raise SystemExit(f"{name} did not start: {ready!r} not seen")


def pose_at(t_s: float) -> np.ndarray:
    """[24, 3] rad: knees, hips and elbows swinging, so the skeleton moves every frame."""
    rv = np.zeros((24, 3))
    w = 2 * np.pi * 0.5 * t_s
    rv[[4, 5], 0] = 0.6 + 0.5 * np.sin([w, w + np.pi])
    rv[[1, 2], 0] = -0.4 * np.sin([w, w + np.pi])
    rv[[18, 19], 1] = 0.8 * np.sin(w)
    return rv


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="publishing window, s")
    ap.add_argument("--rate", type=float, default=60.0, help="poses per second")
    ap.add_argument("--chromium", default="/usr/bin/chromium")
    ap.add_argument("--min-frame-ms", type=float, default=None, help="the page's render spacing (default: its own, 0)")
    a = ap.parse_args()
    from playwright.sync_api import sync_playwright

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    listen = f"127.0.0.1:{free_port()}"
    router = start("router", "router", "--listen", endpoint, ready="(ready)")
    dash = start("dashboard", "dashboard", "--router", endpoint, "--listen", listen, ready="dashboard: serving")
    session = open_session(bus_config({}, router=endpoint), who="bench")
    pub = session.declare_publisher(keys.pose(SUBJECT))
    published: dict[int, float] = {}
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=a.chromium, args=["--no-sandbox"])
            page = browser.new_page(viewport={"width": 1100, "height": 900})
            page.goto(f"http://{listen}/" + ("" if a.min_frame_ms is None else f"?min_frame_ms={a.min_frame_ms:g}"))
            page.wait_for_function("window.imocapDash && imocapDash.connected", timeout=30_000)
            period = 1.0 / a.rate
            sigma = np.full((24, 3), 0.05)

            def publish(k: int) -> None:
                t_ns = k * int(round(1e9 * period))
                pose = Pose(SUBJECT, t_ns, pose_at(k * period), sigma, sigma, mode="full", model_id="bench")
                data = encode_pose(pose)
                published[t_ns] = time.time() * 1e3
                pub.put(data)

            for k in range(int(2 * a.rate)):  # warm-up: the page picks the subject and starts drawing
                publish(k)
                time.sleep(period)
            page.wait_for_function("imocapDash.subject === 'bench/p01'", timeout=30_000)
            page.evaluate("imocapStats.drawn = []; imocapStats.frames = 0")
            published.clear()
            pids = [dash.pid]
            c0, b0, l0, t0 = cpu_s(pids), cpu_s(browser_pids()), os.getloadavg()[0], time.monotonic()
            k0 = int(2 * a.rate)
            for k in range(k0, k0 + int(a.seconds * a.rate)):
                publish(k)
                time.sleep(max(0.0, t0 + (k - k0 + 1) * period - time.monotonic()))
            time.sleep(1.0)
            wall = time.monotonic() - t0
            c1, b1, l1 = cpu_s(pids), cpu_s(browser_pids()), os.getloadavg()[0]
            drawn = page.evaluate("imocapStats.drawn")
            browser.close()
    finally:
        session.close()
        for p in (dash, router):
            stop_process(p, 5.0)
    ok = [d for d in drawn if d[0] in published and d[2] and d[3]]
    lat = np.array([ms - published[t] for t, ms, _, _ in ok])
    at_bridge = np.array([b - published[t] for t, _, _, b in ok])
    rx = np.array([r - published[t] for t, _, r, _ in ok])
    if len(lat) == 0:
        print("dashboard-latency: no published pose was drawn", file=sys.stderr)
        return 1
    p50, p90, p99 = np.percentile(lat, [50, 90, 99])
    print(
        f"dashboard-latency (min_frame_ms {'0' if a.min_frame_ms is None else f'{a.min_frame_ms:g}'}): "
        f"{len(published)} poses published at {a.rate:g} Hz over {a.seconds:g} s, "
        f"{len(lat)} drawn ({100 * len(lat) / len(published):.0f} %)\n"
        f"  published -> drawn: p50 {p50:.1f} ms, p90 {p90:.1f} ms, p99 {p99:.1f} ms, max {lat.max():.1f} ms\n"
        f"  published -> decoded by the dashboard: p50 {np.percentile(at_bridge, 50):.1f} ms, "
        f"p99 {np.percentile(at_bridge, 99):.1f} ms; -> received by the page: p50 {np.percentile(rx, 50):.1f} ms, "
        f"p99 {np.percentile(rx, 99):.1f} ms\n"
        f"  CPU over {wall:.1f} s: dashboard {c1 - c0:.2f} s ({100 * (c1 - c0) / wall:.0f} % of a core), "
        f"browser {b1 - b0:.2f} s; load average {l0:.1f} -> {l1:.1f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
