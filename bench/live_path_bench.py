"""Live path benchmark: CPU per sensor-sample of ingest, fusion and the router at real-time load, loss and latency.

    .venv/bin/python bench/live_path_bench.py                      # ~45 s: 12 nodes at 1 kHz, 20-s window
    .venv/bin/python bench/live_path_bench.py --tree /tmp/old      # the same run on another checkout (A/B)
    .venv/bin/python bench/live_path_bench.py --profile /tmp/prof  # also py-spy the ingest and the fusion

Every part is a separate process, started as a user would: ``imocap router``, ``imocap hub-sim --pty``
(12 nodes at 1 kHz from a procedural walk, the field at 500 Hz), ``imocap ingest`` on that pty, one
``imocap fusion serve`` (shard 0/1), and a counting subscriber (this file with ``--counter``) that takes
every raw and orientation message losslessly. After ``--startup`` seconds of streaming, each process's
CPU time (utime + stime from /proc/<pid>/stat, all threads) is read over a ``--window`` of seconds and
divided by the sensor-samples the subscriber received in it (raw samples for ingest and the router,
orientation samples for fusion). At the end the hub stops, and the bench checks:

- lossless: the raw samples received equal the records the hub wrote intact, and every raw sample got
  exactly one orientation sample (same hub time);
- bit-identical: each sensor's orientations (q, cov, flags) equal ``run_filter`` over the very raw samples
  the bus carried (the offline run);
- latency, per orientation message in the window: raw message arrival → orientation arrival at the
  subscriber (fusion's hop: two router hops, the tick, decode, filter, encode), and hub bytes read by
  ingest (the newest sample's rx_ns) → orientation arrival (adds ingest's batching wait).

``--tree PATH`` runs every process from another checkout (e.g. a ``git worktree`` of an older commit), so
before and after can be interleaved on the same machine under the same load.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


sys.path.insert(0, str(Path(__file__).resolve().parent))
from procs import tree_from_argv  # noqa: E402

TREE = tree_from_argv(sys.argv, ROOT)  # the checkout whose code runs, read before anything imports imocap
sys.path.insert(0, str(TREE))

import argparse  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import signal  # noqa: E402
import subprocess  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from procs import cpu_seconds, cpu_seconds_by_thread, free_port, start  # noqa: E402

SUBJECT = "bench/s01"
NICE = 0  # niceness increment of every process (--nice)
RATE = 1000.0
SERVICES = ("router", "hub-sim", "ingest", "fusion", "counter")


# --- the counting subscriber (its own process)


def counter_main(endpoint: str) -> int:
    """Keep every raw and orientation payload of SUBJECT with its arrival time (nothing decoded while the
    window runs, so that this process takes little CPU from the measured ones); answer ``mark`` (messages so
    far), ``dump PATH`` (decode everything into an .npz) and ``quit`` on stdin, one JSON line each."""
    from imocap.bus import keys
    from imocap.bus.config import BusConfig
    from imocap.bus.lossless import declare_lossless_subscriber
    from imocap.bus.session import open_session

    got: dict[str, list[tuple[int, str, bytes]]] = {"raw": [], "orientation": []}

    def keeper(kind: str):
        box = got[kind]
        return lambda smp: box.append((time.time_ns(), str(smp.key_expr), smp.payload.to_bytes()))

    session = open_session(BusConfig(connect=(endpoint,), open_timeout_s=10.0), who="counter")
    kinds = [(k, form) for k in got for form in (k, f"{k}_bundle") if form in keys.KIND]  # bundles: trees after #14
    subs = [declare_lossless_subscriber(session, keys.pattern(form, subject=SUBJECT), keeper(k)) for k, form in kinds]
    print("counter: ready", flush=True)
    for line in sys.stdin:
        cmd = line.split()
        if not cmd or cmd[0] == "quit":
            break
        if cmd[0] == "mark":
            print(json.dumps({"t_ns": time.time_ns(), **{k: len(v) for k, v in got.items()}}), flush=True)
        elif cmd[0] == "dump":
            _dump(Path(cmd[1]), {k: list(v) for k, v in got.items()})
            print(json.dumps({"dumped": cmd[1]}), flush=True)
    for s, _ in subs:
        s.undeclare()
    session.close()
    return 0


def _dump(path: Path, got: dict[str, list[tuple[int, str, bytes]]]) -> None:
    """Each sensor's raw (t_ns, seq, acc, gyr, mag) and orientation (t_ns, q, cov, flags) streams joined in
    arrival order; per message its arrival time and sample count; and per orientation message its latencies."""
    from imocap.bus import codec

    raw: dict[str, list] = {}
    ori: dict[str, list] = {}
    n = {"raw": [], "orientation": []}
    raw_arrival: dict[tuple[str, int], int] = {}

    def batches(key, payload) -> list:
        m = codec.decode(key, payload)
        return m if isinstance(m, list) else [m]  # a bundle, or one sensor's batch

    for t, key, payload in got["raw"]:
        ms = batches(key, payload)
        for m in ms:
            raw.setdefault(m.sensor, []).append(m)
            raw_arrival[(m.sensor, int(m.t_ns[0]))] = t
        n["raw"].append(sum(len(m) for m in ms))
    lat = []  # (arrival, raw→orientation, rx→orientation) ns, per orientation batch
    for t, key, payload in got["orientation"]:
        ms = batches(key, payload)
        n["orientation"].append(sum(len(m) for m in ms))
        for m in ms:
            ori.setdefault(m.sensor, []).append(m)
            t_raw = raw_arrival.get((m.sensor, int(m.t_ns[0])))
            rx = int(m.rx_ns.max()) if m.rx_ns is not None and len(m.rx_ns) else 0
            if t_raw is not None and rx:
                lat.append((t, t - t_raw, t - rx))

    def joined(msgs, field):
        return np.concatenate([getattr(m, field) for m in msgs])

    arrays = {"latency": np.array(lat, dtype=np.int64).reshape(-1, 3)}
    for kind, items in got.items():
        arrays[f"count/{kind}"] = np.array(n[kind], dtype=np.int64)
        arrays[f"arrival/{kind}"] = np.array([t for t, _, _ in items], dtype=np.int64)
    for s, msgs in raw.items():
        for f in ("t_ns", "seq", "acc", "gyr", "mag"):
            arrays[f"raw/{s}/{f}"] = joined(msgs, f)
    for s, msgs in ori.items():
        for f in ("t_ns", "q_world_from_sensor", "cov", "flags"):
            arrays[f"ori/{s}/{f}"] = joined(msgs, f)
    np.savez(path, **arrays)


class Counter:
    """The counting subscriber process, driven by one-line commands."""

    def __init__(self, endpoint: str, env: dict[str, str]) -> None:
        self.p = subprocess.Popen(
            [sys.executable, __file__, "--counter", endpoint, "--tree", str(TREE)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            bufsize=1,
            env={**os.environ, **env},
            cwd=TREE,
            preexec_fn=(lambda: os.nice(NICE)) if NICE else None,
        )
        line = self.p.stdout.readline()
        if "ready" not in line:
            raise RuntimeError(f"counter did not start: {line!r}")

    def ask(self, cmd: str) -> dict:
        self.p.stdin.write(cmd + "\n")
        self.p.stdin.flush()
        return json.loads(self.p.stdout.readline())

    def close(self) -> None:
        if self.p.poll() is None:
            self.p.stdin.write("quit\n")
            self.p.stdin.flush()
            try:
                self.p.wait(10)
            except subprocess.TimeoutExpired:
                self.p.kill()


# --- the run


def _profile(pids: dict[str, int], seconds: float, out: Path) -> list[subprocess.Popen]:
    """py-spy record of ingest and fusion over the window (speedscope JSON and a flat top list)."""
    spy = Path(sys.executable).with_name("py-spy")
    if not spy.exists():
        raise SystemExit(f"--profile needs py-spy: {sys.executable} -m pip install py-spy")
    out.mkdir(parents=True, exist_ok=True)
    return [
        subprocess.Popen(
            [str(spy), "record", "--pid", str(pids[name]), "--duration", str(int(seconds)), "--rate", "200",
             "--nonblocking", "--threads", "--format", "raw", "--output", str(out / f"{name}.txt")],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        for name in ("ingest", "fusion")
    ]  # fmt: skip


def run(args, tmp: Path) -> dict:
    from imocap.cli._proc import command_argv, stop_process

    env = {"PYTHONPATH": str(TREE)}
    ep = f"tcp/127.0.0.1:{free_port()}"
    logs: dict[str, list[str]] = {s: [] for s in SERVICES}
    procs: dict[str, subprocess.Popen] = {}
    counter = None
    hub_seconds = args.startup + args.window + 2.0
    try:
        procs["router"] = start(
            command_argv("router", "--listen", ep), "(ready)", logs["router"], env=env, cwd=TREE, nice=NICE
        )
        counter = Counter(ep, env)
        procs["counter"] = counter.p
        fusion = ["fusion", "serve", "--router", ep, "--state-dir", str(tmp / "state"), "--instance", "bench"]
        procs["fusion"] = start(
            command_argv(*fusion), "fusion: shard", logs["fusion"], env=env, cwd=TREE, timeout_s=180, nice=NICE
        )
        hub = ["hub-sim", "--pty", str(tmp / "hub"), "--nodes", str(args.nodes), "--rate", f"{RATE:g}",
               "--seconds", f"{hub_seconds:g}", "--wait-start", "--subject", SUBJECT,
               "--write-ingest-config", str(tmp / "ingest.json5"), "--report", str(tmp / "hub.json")]  # fmt: skip
        procs["hub-sim"] = start(command_argv(*hub), "waiting for START", logs["hub-sim"], env=env, cwd=TREE, nice=NICE)
        if args.batch_samples:
            _set_batch_samples(tmp / "ingest.json5", args.batch_samples)
        ingest = ["ingest", "--config", str(tmp / "ingest.json5"), "--port", str(tmp / "hub"), "--router", ep]
        procs["ingest"] = start(
            command_argv(*ingest), "ingest: publishing", logs["ingest"], env=env, cwd=TREE, nice=NICE
        )
        time.sleep(args.startup)
        pids = {s: p.pid for s, p in procs.items()}
        spies = _profile(pids, args.window, args.profile) if args.profile else []
        threads0 = {s: cpu_seconds_by_thread(pids[s]) for s in ("ingest", "fusion")}
        cpu0, m0, load0 = {s: cpu_seconds(pid) for s, pid in pids.items()}, counter.ask("mark"), os.getloadavg()
        time.sleep(args.window)
        cpu1, m1 = {s: cpu_seconds(pid) for s, pid in pids.items()}, counter.ask("mark")
        threads1 = {s: cpu_seconds_by_thread(pids[s]) for s in ("ingest", "fusion")}
        load1 = os.getloadavg()
        for s in spies:
            s.wait(30)
        if procs["hub-sim"].wait(hub_seconds + 30) != 0:
            raise RuntimeError("hub-sim failed: " + "\n".join(logs["hub-sim"][-10:]))
        report = json.loads((tmp / "hub.json").read_text())
        written = sum(report["records_intact_written"].values())
        deadline, last = time.monotonic() + 60, None
        while time.monotonic() < deadline:  # until the messages stop coming (the hub has stopped)
            m = counter.ask("mark")
            if last is not None and (m["raw"], m["orientation"]) == last and m["orientation"] >= m["raw"]:
                break
            last = (m["raw"], m["orientation"])
            time.sleep(1.0)
        counter.ask(f"dump {tmp / 'streams.npz'}")
    finally:
        if counter is not None:
            counter.close()
        for name in ("ingest", "hub-sim", "fusion", "router"):
            if name in procs:
                stop_process(procs[name], 10)
    wall_s = (m1["t_ns"] - m0["t_ns"]) * 1e-9
    z = np.load(tmp / "streams.npz")
    n_raw, n_ori = (int(z[f"count/{k}"][m0[k] : m1[k]].sum()) for k in ("raw", "orientation"))
    per = {"ingest": n_raw, "router": n_raw, "fusion": n_ori, "hub-sim": n_raw, "counter": n_raw + n_ori}
    cpu = {s: cpu1[s] - cpu0[s] for s in pids}
    out = {
        "tree": str(TREE),
        "load_average": [round(x, 2) for x in (*load0, *load1)],
        "window_s": round(wall_s, 2),
        "sensor_samples_in_window": {"raw": n_raw, "orientation": n_ori},
        "cpu_s": {s: round(v, 3) for s, v in cpu.items()},
        "us_per_sensor_sample": {s: round(cpu[s] / max(per[s], 1) * 1e6, 2) for s in SERVICES},
        "core_share": {s: round(cpu[s] / wall_s, 3) for s in SERVICES},
        "us_per_sensor_sample_by_thread": {
            s: {
                name: round((t - threads0[s].get(name, 0.0)) / max(per[s], 1) * 1e6, 2)
                for name, t in sorted(threads1[s].items(), key=lambda x: -x[1])
                if t - threads0[s].get(name, 0.0) > 0
            }
            for s in threads1
        },
    }
    out.update(check(tmp / "streams.npz", written, m0["t_ns"], m1["t_ns"], args.nodes))
    return out


def _set_batch_samples(config: Path, n: int) -> None:
    """Set ``batch_samples`` (samples a raw message) in the ingest configuration hub-sim wrote."""
    import json5

    doc = json5.loads(config.read_text())
    (doc["ingest"] if "ingest" in doc else doc)["batch_samples"] = int(n)
    config.write_text(json.dumps(doc, indent=2))


def check(path: Path, written: int, t0_ns: int, t1_ns: int, n_nodes: int) -> dict:
    """Loss, one orientation per raw sample, live = offline bit for bit, and the window's latencies."""
    from imocap.core.fusion.run import run_filter

    z = np.load(path)
    sensors = sorted({k.split("/")[1] for k in z.files if k.startswith("raw/")})
    n_raw = sum(z[f"raw/{s}/t_ns"].shape[0] for s in sensors)
    n_ori = sum(z[f"ori/{s}/t_ns"].shape[0] for s in sensors if f"ori/{s}/t_ns" in z.files)
    seq_gaps = sum(int(np.count_nonzero(np.diff(z[f"raw/{s}/seq"].astype(np.int64)) != 1)) for s in sensors)
    same_t, identical = 0, 0
    for s in sensors:
        if f"ori/{s}/t_ns" not in z.files:
            continue
        t = z[f"raw/{s}/t_ns"]
        same_t += bool(np.array_equal(z[f"ori/{s}/t_ns"], t))
        off = run_filter(z[f"raw/{s}/acc"], z[f"raw/{s}/gyr"], z[f"raw/{s}/mag"], RATE, t_ns=t)
        identical += bool(
            np.array_equal(z[f"ori/{s}/q_world_from_sensor"], off.q_world_from_sensor)
            and np.array_equal(z[f"ori/{s}/cov"], off.cov)
            and np.array_equal(z[f"ori/{s}/flags"], off.flags.astype(np.uint32))
        )
    lat = z["latency"]
    lat = lat[(lat[:, 0] >= t0_ns) & (lat[:, 0] < t1_ns)]

    def pct(col):
        v = lat[:, col] * 1e-6
        return {"p50": round(float(np.percentile(v, 50)), 2), "p99": round(float(np.percentile(v, 99)), 2)}

    return {
        "messages_per_burst": {k: _burst_size(z[f"arrival/{k}"], t0_ns, t1_ns) for k in ("raw", "orientation")},
        "samples": {"hub_wrote": written, "raw_received": n_raw, "orientations": n_ori, "raw_seq_gaps": seq_gaps},
        "lossless": bool(n_raw == written and n_ori == n_raw and seq_gaps == 0 and len(sensors) == n_nodes),
        "orientation_times_equal_raw": f"{same_t}/{n_nodes}",
        "live_equals_offline": f"{identical}/{n_nodes}",
        "latency_ms": {"raw_to_orientation": pct(1), "hub_read_to_orientation": pct(2), "messages": int(lat.shape[0])},
    }


def _burst_size(arrival_ns: np.ndarray, t0_ns: int, t1_ns: int, gap_ns: int = 1_000_000) -> float:
    """Mean messages per burst at the subscriber in the window: arrivals closer than ``gap_ns`` form one burst.
    A message that arrives alone costs a wake-up of every process on its way (measured: ~70 µs CPU of a
    publisher per put spread out, ~13 µs in a burst), so 12 sensors' batches should travel together."""
    t = np.sort(arrival_ns[(arrival_ns >= t0_ns) & (arrival_ns < t1_ns)])
    if t.size == 0:
        return 0.0
    return round(float(t.size / (1 + np.count_nonzero(np.diff(t) > gap_ns))), 2)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--nodes", type=int, default=12, help="hub nodes (sensors), each at 1 kHz (default 12)")
    ap.add_argument("--startup", type=float, default=6.0, help="streaming seconds before the window (default 6)")
    ap.add_argument("--window", type=float, default=20.0, help="seconds of CPU measurement (default 20)")
    ap.add_argument("--batch-samples", type=int, default=0, help="samples a raw message (default: ingest's, 10)")
    ap.add_argument(
        "--nice", type=int, default=0, help="niceness of every process (e.g. -10 as root on a busy machine)"
    )
    ap.add_argument("--tree", type=Path, default=ROOT, help="checkout whose code runs every process (default this)")
    ap.add_argument("--profile", type=Path, default=None, help="py-spy ingest and fusion over the window into DIR")
    ap.add_argument("--json", type=Path, default=None, help="also write the result here")
    ap.add_argument("--counter", metavar="ENDPOINT", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.counter:
        return counter_main(a.counter)
    global NICE
    NICE = a.nice
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # stopped (e.g. by timeout): stop the processes too
    with tempfile.TemporaryDirectory(prefix="live-bench-") as d:
        out = run(a, Path(d))
    text = json.dumps(out, indent=2)
    print(text)
    if a.json:
        a.json.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
