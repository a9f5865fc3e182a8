"""The bus's own CPU cost: 12 lossless streams at 100 messages/s, their puts in a burst or spread, or one bundle.

    .venv/bin/python bench/zenoh_burst_cost.py          # ~2 min: a router, then per style a subscriber and a publisher

The publisher uses the services' advanced publisher (imocap.bus.lossless) and the subscriber the advanced
subscriber, 1.1 kB payloads as a 10-sample ImuBatch. Styles: ``spread`` (the 12 puts of a 10-ms tick evenly over
the tick), ``burst`` (all 12 at the tick's start), ``bundle`` (one 13.2-kB message a tick on one key, as ingest
puts an ImuBundle), ``none`` (the publisher's loop with no put: its own cost); the bundle also with the subscriber
handing each message to its main thread (``handoff``), pulling it there (``pull``) or taking it on zenoh's
network thread (``direct``), see ``subscriber``. CPU of each process from /proc over 8 s; µs per tick = (CPU −
the ``none`` run's) / ticks, and per message for the 12-message styles.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(1, str(Path(__file__).resolve().parent))

STREAMS, TICK_S, PAYLOAD, WINDOW_S = 12, 0.01, 1100, 8.0
RECEIVE = ("callback", "handoff", "pull", "direct")  # how the subscriber takes a message (subscriber())


def _session(endpoint: str):
    from imocap.bus.config import BusConfig
    from imocap.bus.session import open_session

    return open_session(BusConfig(connect=(endpoint,), open_timeout_s=10.0), who="burst-bench")


def subscriber(endpoint: str, seconds: float, receive: str = "callback") -> None:
    """Count what arrives on ``burst/**`` for ``seconds``: in zenoh's callback thread (``callback``), handed from
    it to the main thread under a Condition (``handoff``, as the fusion service gathers a tick), pulled by
    the main thread from the subscriber's FIFO channel (``pull``: ``recv()``, no Python callback thread), or in
    a callback on zenoh's network thread (``direct``: ``handlers.Callback(cb, indirect=False)``)."""
    import threading

    from imocap.bus.lossless import declare_lossless_subscriber

    s, n, end = _session(endpoint), [0], time.monotonic() + seconds
    if receive == "pull":
        sub, _ = declare_lossless_subscriber(s, "burst/**", None)
        threading.Timer(seconds, s.close).start()  # close() ends a blocked recv()
        try:
            while True:
                sub.recv().payload.to_bytes()
                n[0] += 1
        except Exception:  # noqa: BLE001 - the closed session's recv
            pass
        print(n[0], flush=True)
        return
    else:
        cond, box = threading.Condition(), []

        def on_sample(sample):
            payload = sample.payload.to_bytes()
            if receive == "handoff":
                with cond:
                    box.append(payload)
                    cond.notify()
            else:
                n[0] += 1

        if receive == "direct":  # on zenoh's network thread, no callback thread of its own
            import zenoh

            declare_lossless_subscriber(s, "burst/**", zenoh.handlers.Callback(on_sample, indirect=False))
        else:
            declare_lossless_subscriber(s, "burst/**", on_sample)
        while time.monotonic() < end:
            if receive == "handoff":
                with cond:
                    cond.wait(0.1)
                    n[0] += len(box)
                    box.clear()
            else:
                time.sleep(0.1)
    print(n[0], flush=True)
    s.close()


def publisher(endpoint: str, style: str, seconds: float) -> None:
    from imocap.bus.lossless import declare_lossless_publisher

    s = _session(endpoint)
    bundle = style == "bundle"
    pubs = [declare_lossless_publisher(s, f"burst/s{i}/raw") for i in range(1 if bundle else STREAMS)]
    payload = bytes(PAYLOAD * STREAMS if bundle else PAYLOAD)
    t0, k = time.monotonic(), 0
    while time.monotonic() - t0 < seconds:
        tick = t0 + k * TICK_S
        for i, p in enumerate(pubs):
            at = tick + (i * TICK_S / STREAMS if style == "spread" else 0.0)
            time.sleep(max(0.0, at - time.monotonic()))
            if style != "none":
                p.put(payload)
        k += 1
    s.close()


def _run_style(endpoint: str, style: str, receive: str = "callback") -> dict[str, float]:
    from procs import cpu_seconds

    me = [sys.executable, __file__]
    sub = subprocess.Popen([*me, "--sub", endpoint, str(WINDOW_S + 6), receive], stdout=subprocess.PIPE, text=True)
    time.sleep(2.0)
    pub = subprocess.Popen([*me, "--pub", endpoint, style, str(WINDOW_S + 2)])
    time.sleep(1.0)
    c0 = {"pub": cpu_seconds(pub.pid), "sub": cpu_seconds(sub.pid)}
    time.sleep(WINDOW_S)
    c1 = {"pub": cpu_seconds(pub.pid), "sub": cpu_seconds(sub.pid)}
    pub.wait()
    received = int(sub.communicate()[0].split()[-1])
    return {**{k: c1[k] - c0[k] for k in c0}, "received": received}


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1] == "--sub":
        subscriber(sys.argv[2], float(sys.argv[3]), sys.argv[4])
        return 0
    if len(sys.argv) > 1 and sys.argv[1] == "--pub":
        publisher(sys.argv[2], sys.argv[3], float(sys.argv[4]))
        return 0
    from procs import free_port, start

    from imocap.cli._proc import command_argv, stop_process

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = start(command_argv("router", "--listen", endpoint), "(ready)", [])
    try:
        runs = {style: _run_style(endpoint, style) for style in ("none", "spread", "burst", "bundle")}
        for receive in RECEIVE[1:]:
            runs[f"bundle, {receive}"] = _run_style(endpoint, "bundle", receive)
    finally:
        stop_process(router, 10)
    ticks = WINDOW_S / TICK_S
    for style in ("spread", "burst", "bundle", *(f"bundle, {r}" for r in RECEIVE[1:])):
        r = runs[style]
        put = (r["pub"] - runs["none"]["pub"]) / ticks * 1e6
        deliver = (r["sub"] - runs["none"]["sub"]) / ticks * 1e6
        per_msg = "" if style.startswith("bundle") else f" ({put / STREAMS:.1f} / {deliver / STREAMS:.1f} us a message)"
        got = r["received"]
        print(f"{style}: publisher {put:.0f} us, subscriber {deliver:.0f} us CPU a tick{per_msg}, {got} received")
    return 0


if __name__ == "__main__":
    sys.exit(main())
