"""Fusion service benchmark: CPU per sensor-sample of the filter step and of a live replica, and latency.

    .venv/bin/python bench/fusion_service_bench.py                  # ~60 s
    .venv/bin/python bench/fusion_service_bench.py --seconds 20 --step-seconds 20

1. filter step, in this process, on a synthetic 6-sensor walk at 1 kHz cut into the service's ticks
   (10 samples per sensor): the bank's one batched call per tick (what the service runs), the bank
   called once per sensor and tick, and the core's public ``run_block`` batched per tick (which packs
   and unpacks the state dict on every call). CPU seconds per sensor-sample (process time).
2. live: a real router and one ``imocap fusion serve`` process (shard 0/1); this process publishes the
   six raw streams at 1 kHz in real time (10-sample ImuBatch messages, lossless publishers) and
   subscribes to the orientations. Reported: the replica's CPU (utime + stime from /proc) per fused
   sample over the streaming window, and the raw → orientation latency per message (publish time
   here → arrival here, same clock: two router hops, the tick's gathering wait and the filter step),
   p50/p99; plus the replica's own receive → publish time from its status.
3. capacity (``--capacity``): the same replica fed as fast as the lossless publishers allow; the
   sensor-samples per second it sustains and its CPU per sample.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(1, str(Path(__file__).resolve().parent))

from procs import cpu_seconds as _cpu_s  # noqa: E402
from procs import free_port as _free_port  # noqa: E402
from procs import start as _start  # noqa: E402

from imocap.cli._proc import command_argv  # noqa: E402
from imocap.core.fusion.ekf2 import run_block  # noqa: E402
from imocap.core.fusion.state import Ekf2State  # noqa: E402
from services.fusion.bank import Block, SensorBank  # noqa: E402

RATE = 1000.0
MSG = 10  # samples per raw message (ingest's batch_samples)
SUBJECT = "bench/s01"


def walk(seconds: float):
    from imocap.core.sim import synthesize_recording

    return synthesize_recording("walk", seconds, RATE, seed=0)


def bench_step(rec) -> dict:
    T, S = rec.n_samples, len(rec.sensors)
    t = rec.t_ns
    ticks = [slice(a, min(a + MSG, T)) for a in range(0, T, MSG)]
    keys = [(SUBJECT, s) for s in rec.sensors]
    out = {}

    bank = SensorBank()
    for k in keys:
        bank.add(k, Ekf2State.initial(1, RATE))
    bank.step({keys[0]: Block(rec.gyr[:2, 0], rec.acc[:2, 0], rec.mag[:2, 0], t[:2] - 10**9)})  # load code
    c0 = time.process_time()
    for sl in ticks:
        bank.step({k: Block(rec.gyr[sl, s], rec.acc[sl, s], rec.mag[sl, s], t[sl]) for s, k in enumerate(keys)})
    out["bank, one call per tick (6 × 10)"] = (time.process_time() - c0) / (T * S)

    bank = SensorBank()
    for k in keys:
        bank.add(k, Ekf2State.initial(1, RATE))
    c0 = time.process_time()
    for sl in ticks:
        for s, k in enumerate(keys):
            bank.step({k: Block(rec.gyr[sl, s], rec.acc[sl, s], rec.mag[sl, s], t[sl])})
    out["bank, one call per sensor and tick (10)"] = (time.process_time() - c0) / (T * S)

    st = Ekf2State.initial(S, RATE)
    c0 = time.process_time()
    for sl in ticks:
        st, _ = run_block(st, rec.gyr[sl], rec.acc[sl], rec.mag[sl], t[sl])
    out["core run_block per tick (6 × 10, packs the state each call)"] = (time.process_time() - c0) / (T * S)

    st = Ekf2State.initial(S, RATE)
    c0 = time.process_time()
    st, _ = run_block(st, rec.gyr, rec.acc, rec.mag, t)
    out["core run_block, whole recording in one call (offline)"] = (time.process_time() - c0) / (T * S)

    # what the service adds per message besides the bus: protobuf decode of the raw, encode of the orientation
    from imocap.bus.codec import ImuSamples, Orientations, decode_imu, encode_imu, encode_orientation

    sl = slice(0, MSG)
    raw = encode_imu(ImuSamples(SUBJECT, "x", t[sl], rec.acc[sl, 0], rec.gyr[sl, 0], rec.mag[sl, 0], rx_ns=t[sl]))
    o = Orientations(
        SUBJECT,
        "x",
        t[sl],
        np.tile([1.0, 0, 0, 0], (MSG, 1)),
        np.zeros((MSG, 3, 3)),
        np.zeros((MSG, 3)),
        np.zeros(MSG, np.uint32),
        t[sl],
        "ekf2/x",
    )
    n = 5000
    c0 = time.process_time()
    for _ in range(n):
        decode_imu(raw)
        encode_orientation(o)
    out["protobuf: decode ImuBatch + encode OrientationBatch (10 samples)"] = (time.process_time() - c0) / (n * MSG)
    return out


def bench_live(rec, seconds: float, capacity: bool, tmp: Path, batch_wait_ms: float | None = None) -> dict:
    from imocap.bus import codec, keys
    from imocap.bus.codec import ImuSamples, encode_imu
    from imocap.bus.config import BusConfig
    from imocap.bus.lossless import declare_lossless_publisher, declare_lossless_subscriber
    from imocap.bus.session import open_session

    ep = f"tcp/127.0.0.1:{_free_port()}"
    logs: dict[str, list[str]] = {"router": [], "fusion": []}
    router = _start(command_argv("router", "--listen", ep), "(ready)", logs["router"])
    fusion = None
    session = None
    try:
        fusion = _start(
            command_argv("fusion", "serve", "--router", ep, "--state-dir", str(tmp / "state"), "--instance", "bench")
            + ([] if batch_wait_ms is None else ["--batch-wait-ms", str(batch_wait_ms)]),
            "fusion: shard",
            logs["fusion"],
        )
        session = open_session(BusConfig(connect=(ep,), open_timeout_s=10.0), who="bench")
        sent: dict[tuple[str, int], int] = {}
        lat: list[int] = []
        n_got = [0]
        status = {}
        lock = threading.Lock()

        def on_ori(smp) -> None:
            now = time.time_ns()
            o = codec.decode_orientation(smp.payload.to_bytes())
            with lock:
                t_put = sent.get((o.sensor, int(o.t_ns[0])))
                if t_put is not None:
                    lat.append(now - t_put)
                n_got[0] += len(o)

        def on_status(smp) -> None:
            st = codec.Status.FromString(smp.payload.to_bytes())
            status.update(st.rates)

        sub, _ = declare_lossless_subscriber(session, keys.pattern("orientation", subject=SUBJECT), on_ori)
        ssub = session.declare_subscriber(keys.status("fusion", "bench"), on_status)
        pubs = {s: declare_lossless_publisher(session, keys.imu_raw(SUBJECT, s)) for s in rec.sensors}
        T = min(rec.n_samples, int(seconds * RATE))
        payloads = []
        for a in range(0, T, MSG):
            sl = slice(a, min(a + MSG, T))
            row = []
            for s, name in enumerate(rec.sensors):
                b = ImuSamples(
                    SUBJECT,
                    name,
                    rec.t_ns[sl],
                    rec.acc[sl, s],
                    rec.gyr[sl, s],
                    rec.mag[sl, s],
                    rx_ns=np.zeros(sl.stop - sl.start, np.int64),
                )
                row.append((name, int(rec.t_ns[sl.start]), encode_imu(b)))
            payloads.append(row)
        time.sleep(1.0)
        cpu0, w0 = _cpu_s(fusion.pid), time.monotonic()
        period = MSG / RATE
        for i, row in enumerate(payloads):
            if not capacity:
                wait = w0 + i * period - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
            for name, t0, data in row:
                with lock:
                    sent[(name, t0)] = time.time_ns()
                pubs[name].put(data)
        expected = T * len(rec.sensors)
        deadline = time.monotonic() + 60
        while n_got[0] < expected and time.monotonic() < deadline:
            time.sleep(0.01)
        w1, cpu1 = time.monotonic(), _cpu_s(fusion.pid)
        time.sleep(1.2)  # one more status
        got = n_got[0]
        lat_ms = np.array(lat) * 1e-6
        out = {
            "samples": got,
            "expected": expected,
            "wall_s": w1 - w0,
            "cpu_s": cpu1 - cpu0,
            "cpu_per_sample_us": (cpu1 - cpu0) / max(got, 1) * 1e6,
            "rate_samples_per_s": got / (w1 - w0),
            "latency_ms_p50": float(np.percentile(lat_ms, 50)),
            "latency_ms_p99": float(np.percentile(lat_ms, 99)),
            "latency_ms_max": float(lat_ms.max()),
            "messages": int(lat_ms.size),
            "service_hop_ms_p50": status.get("hop_latency_ms_p50", float("nan")),
            "service_hop_ms_p99": status.get("hop_latency_ms_p99", float("nan")),
        }
        sub.undeclare()
        ssub.undeclare()
        return out
    finally:
        if session is not None:
            session.close()
        for p in (fusion, router):
            if p is not None and p.poll() is None:
                p.terminate()
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="live streaming length (s of 1 kHz data)")
    ap.add_argument("--step-seconds", type=float, default=20.0, help="length of the walk for the step benchmark")
    ap.add_argument("--capacity", action="store_true", help="also feed a replica as fast as it takes it")
    ap.add_argument("--batch-wait-ms", type=float, default=None, help="the replica's --batch-wait-ms (default 2)")
    ap.add_argument("--live-only", action="store_true", help="skip the filter-step part")
    a = ap.parse_args(argv)
    print(f"load average before: {os.getloadavg()}")
    rec = walk(max(a.seconds, a.step_seconds))
    if not a.live_only:
        print("1. filter step, µs CPU per sensor-sample (6 sensors, 1 kHz, ticks of 10 samples):")
        for k, v in bench_step(rec).items():
            print(f"   {k:62s} {v * 1e6:7.2f} µs")
    with tempfile.TemporaryDirectory() as d:
        live = bench_live(rec, a.seconds, False, Path(d), a.batch_wait_ms)
        wait = 2.0 if a.batch_wait_ms is None else a.batch_wait_ms
        print(f"2. live replica, 6 sensors at 1 kHz real time (batch wait {wait:g} ms):")
        for k, v in live.items():
            print(f"   {k:24s} {v:.4g}" if isinstance(v, float) else f"   {k:24s} {v}")
        if a.capacity:
            cap = bench_live(rec, a.seconds, True, Path(d) / "cap", a.batch_wait_ms)
            print("3. capacity (fed as fast as the lossless publishers allow):")
            for k, v in cap.items():
                print(f"   {k:24s} {v:.4g}" if isinstance(v, float) else f"   {k:24s} {v}")
    print(f"load average after: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
