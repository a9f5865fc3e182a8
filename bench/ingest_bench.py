"""Ingest benchmark: hub frames parsed and published per second on one core, and hub-byte → bus latency.

    .venv/bin/python bench/ingest_bench.py                 # all three parts, ~40 s
    .venv/bin/python bench/ingest_bench.py --frames 50000 --latency-seconds 10

1. decoder: ReferenceHubDecoder (per frame) vs HubDecoder (numpy over the buffer), 7 nodes a frame.
2. pipeline: decode + datasheet scaling + batching + protobuf + lossless publish (BLOCK) of a
   pre-encoded stream, in this process (pinned to one core), to a real router with a subscriber
   process counting every message. Target: ≥ 10× the load of 7 nodes at 1 kHz = 10,000 frames/s.
3. latency: a real ingest process reads a TCP hub fed at 1 kHz (7 nodes); the time from a frame's
   bytes being written to the message holding it arriving at a subscriber, p50/p99 — for the
   sample that completes a batch (pipeline latency) and over all samples (plus batching wait).
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(1, str(Path(__file__).resolve().parent))

from procs import free_port as _free_port  # noqa: E402

from imocap.cli._proc import command_argv  # noqa: E402
from imocap.core.hub.decoder import HubDecoder, ReferenceHubDecoder  # noqa: E402
from imocap.core.hub.frame import random_frames  # noqa: E402

N_NODES = 7
SENSORS = [f"n{i}" for i in range(1, N_NODES + 1)]


def stream(F: int, seed: int = 0) -> bytes:
    return random_frames(F, N_NODES, seed=seed).tobytes()


def bench_decoder(F: int, chunk: int = 65536) -> dict:
    data = stream(F)
    out = {}
    for cls in (ReferenceHubDecoder, HubDecoder):
        d = cls()
        t0 = time.process_time()
        n = 0
        for i in range(0, len(data), chunk):
            n += d.feed(data[i : i + chunk]).n_frames
        dt = time.process_time() - t0
        assert n == F, (cls.__name__, n)
        out[cls.__name__] = F / dt
    return out


def _router(port: int) -> subprocess.Popen:
    p = subprocess.Popen(
        command_argv("router", "--listen", f"tcp/127.0.0.1:{port}"),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    for line in p.stdout:
        if "(ready)" in line:
            break
    threading.Thread(target=lambda: [None for _ in p.stdout], daemon=True).start()
    return p


COUNTER = r"""
import sys, time, threading
sys.path.insert(0, sys.argv[3])
from imocap.bus.config import BusConfig
from imocap.bus.session import open_session
from imocap.bus.lossless import declare_lossless_subscriber
s = open_session(BusConfig(connect=(sys.argv[1],), open_timeout_s=10))
n = [0]; done = threading.Event(); want = int(sys.argv[2])
def on(smp):
    n[0] += 1
    if n[0] >= want: done.set()
sub = declare_lossless_subscriber(s, "mocap/**", on)
print("ready", flush=True)
done.wait(120)
print(n[0], time.time(), flush=True)
s.close()
"""


def bench_pipeline(F: int, port: int) -> dict:
    """Decode + pipeline + publish in this process (one core), a subscriber process counts."""
    from imocap.bus.codec import encode_imu
    from imocap.bus.config import BusConfig
    from imocap.bus.lossless import declare_lossless_publisher
    from imocap.bus.session import open_session
    from services.ingest.config import load_ingest_config
    from services.ingest.pipeline import IngestPipeline

    data = stream(F)
    cfg = load_ingest_config({}, {}, port="bench", nodes=",".join(f"{i}={s}" for i, s in enumerate(SENSORS, 1)))
    msgs = F * N_NODES // cfg.batch_samples
    ep = f"tcp/127.0.0.1:{port}"
    counter = subprocess.Popen(
        [sys.executable, "-c", COUNTER, ep, str(msgs), str(ROOT)], stdout=subprocess.PIPE, text=True
    )
    assert counter.stdout.readline().strip() == "ready"
    os.sched_setaffinity(0, {0})
    session = open_session(BusConfig(connect=(ep,), open_timeout_s=10))
    pubs = {s: declare_lossless_publisher(session, f"mocap/bench/p1/imu/{s}/raw") for s in SENSORS}
    time.sleep(1.0)  # let the subscriber's declarations reach the publishers
    pipe = IngestPipeline(cfg)
    dec = HubDecoder()
    w0, c0 = time.time(), time.process_time()
    sent = 0
    for i in range(0, len(data), 65536):
        for b in pipe.process(dec.feed(data[i : i + 65536], time.time_ns())):
            pubs[b.sensor].put(encode_imu(b))
            sent += 1
    w1, c1 = time.time(), time.process_time()
    got, t_last = counter.stdout.readline().split()
    counter.wait(30)
    session.close()
    os.sched_setaffinity(0, set(range(os.cpu_count())))
    return {
        "frames": F,
        "messages": sent,
        "received": int(got),
        "frames_per_s_publish": F / (w1 - w0),
        "frames_per_cpu_s": F / (c1 - c0),
        "frames_per_s_delivered": F / (float(t_last) - w0),
    }


def bench_latency(seconds: float, port: int, tmp: Path) -> dict:
    """A real ingest process, a TCP hub at 1 kHz written from this process, a subscriber here."""
    from imocap.bus import codec
    from imocap.bus.config import BusConfig
    from imocap.bus.lossless import declare_lossless_subscriber
    from imocap.bus.session import open_session

    F = int(seconds * 1000)
    data = stream(F, seed=1)
    L = len(data) // F
    hub_port = _free_port()
    srv = socket.create_server(("127.0.0.1", hub_port))
    ep = f"tcp/127.0.0.1:{port}"
    nodes = ",".join(f"{i}={s}" for i, s in enumerate(SENSORS, 1))
    ing = subprocess.Popen(
        command_argv(
            "ingest",
            "--port",
            f"socket://127.0.0.1:{hub_port}",
            "--router",
            ep,
            "--subject",
            "bench/p1",
            "--nodes",
            nodes,
        ),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    conn, _ = srv.accept()
    conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    for line in ing.stdout:
        if "publishing" in line:
            break
    threading.Thread(target=lambda: [None for _ in ing.stdout], daemon=True).start()
    write_ns = np.zeros(F, np.int64)
    lat_last, lat_all = [], []
    lock = threading.Lock()

    def on(smp):
        now = time.time_ns()
        m = codec.decode_imu(smp.payload.to_bytes())
        seq = m.seq.astype(np.int64)
        with lock:
            lat_last.append(now - write_ns[seq[-1]])
            lat_all.extend((now - write_ns[seq]).tolist())

    s = open_session(BusConfig(connect=(ep,), open_timeout_s=10))
    sub, _ = declare_lossless_subscriber(s, "mocap/bench/**", on)
    time.sleep(1.0)
    t0 = time.perf_counter()
    for i in range(F):
        due = t0 + i / 1000.0
        while time.perf_counter() < due:
            time.sleep(max(0.0, due - time.perf_counter() - 0.0002))
        write_ns[i] = time.time_ns()
        conn.sendall(data[i * L : (i + 1) * L])
    time.sleep(1.0)
    ing.terminate()
    ing.wait(10)
    conn.close()
    s.close()
    a, b = np.array(lat_last) / 1e6, np.array(lat_all) / 1e6
    return {
        "samples": int(b.size),
        "messages": int(a.size),
        "batch_complete_ms": {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99))},
        "all_samples_ms": {"p50": float(np.percentile(b, 50)), "p99": float(np.percentile(b, 99))},
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=50_000, help="frames for the decoder and pipeline parts")
    ap.add_argument("--latency-seconds", type=float, default=10.0)
    ap.add_argument("--skip-latency", action="store_true")
    args = ap.parse_args(argv)
    out = {"decoder_frames_per_cpu_s": bench_decoder(args.frames)}
    print(json.dumps(out), flush=True)
    port = _free_port()
    router = _router(port)
    try:
        out["pipeline"] = bench_pipeline(args.frames, port)
        print(json.dumps(out["pipeline"]), flush=True)
        if not args.skip_latency:
            import tempfile

            out["latency"] = bench_latency(args.latency_seconds, port, Path(tempfile.mkdtemp()))
            print(json.dumps(out["latency"]), flush=True)
    finally:
        router.terminate()
        router.wait(10)
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
