"""What mutual TLS costs on the raw path: messages/s and one-way latency, plain tcp vs tls, in the same run.

    .venv/bin/python bench/tls_cost.py                    # ~80 s: 3 interleaved rounds of each transport
    .venv/bin/python bench/tls_cost.py --rounds 1 --seconds 2 --json /tmp/tls.json

Each round starts, as a user would, an ``imocap router`` (``--listen tcp/...`` or ``tls/...`` with
``--tls-ca/--tls-cert/--tls-key``, i.e. mutual TLS, certificates from ``imocap.security.certs`` in a temporary
folder), a subscriber process and a publisher process (this file with ``--worker``), both clients of the router,
with client certificates on the tls rounds. The message is a real raw message: an ImuBatch of 10 samples
(``codec.encode_imu``, as ingest publishes), behind a 17-byte header (phase, sequence, send time).

- paced: ``--rate`` messages/s (default 1200: 12 sensors at 1 kHz in batches of 10, the live path's load) for
  ``--seconds``; one-way latency publisher put → subscriber callback (CLOCK_MONOTONIC of the one machine),
  p50/p99/max;
- flood: as fast as the publisher can put (CongestionControl.BLOCK, nothing lost) for ``--seconds``;
  messages/s received.

CPU seconds (utime + stime, /proc) of router, publisher and subscriber over each phase are reported beside the
wall figures, since the machine may be shared. Rounds alternate tcp, tls, tcp, tls, ... With ``--acl`` each round
also runs the router configuration ``imocap acl`` generates (mutual TLS and access control; the one member a
pipeline of the site), with the refusal log (default) and with ``--no-refusal-log``.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(1, str(Path(__file__).resolve().parent))

import argparse  # noqa: E402
import json  # noqa: E402
import struct  # noqa: E402
import tempfile  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from procs import cpu_seconds, free_port, start  # noqa: E402

KEY = "mocap/bench/p01/imu/left_wrist/raw"
HEADER = struct.Struct("<BQq")  # phase (0 paced, 1 flood, 2 end), sequence, send time (monotonic ns)
PACED, FLOOD, END = 0, 1, 2


def raw_message(samples: int = 10) -> bytes:
    """An encoded ImuBatch of ``samples`` samples, as ingest publishes it."""
    from imocap.bus.codec import ImuSamples, encode_imu

    rng = np.random.default_rng(0)
    t = np.arange(samples, dtype=np.int64) * 1_000_000
    return encode_imu(
        ImuSamples(
            "bench/p01",
            "left_wrist",
            t,
            rng.normal(size=(samples, 3)),
            rng.normal(size=(samples, 3)),
            rng.normal(size=(samples, 3)),
            temp=np.full(samples, 30.0),
            status=np.zeros(samples, np.uint32),
            rx_ns=t,
            seq=np.arange(samples, dtype=np.uint64),
        )
    )


def _session(endpoint: str, tls: list[str]):
    from imocap.bus.config import BusConfig
    from imocap.bus.session import open_session
    from imocap.security.tls import TlsFiles

    files = TlsFiles(*tls) if tls else None
    return open_session(BusConfig(connect=(endpoint,), tls=files, open_timeout_s=20.0), who="bench")


def worker_sub(endpoint: str, tls: list[str]) -> None:
    """Count messages per phase and keep the paced phase's latencies; print one JSON line at END."""
    got = {PACED: 0, FLOOD: 0}
    first_last = {FLOOD: [None, None]}
    latencies: list[int] = []
    done = threading.Event()

    def on_sample(sample) -> None:
        now = time.monotonic_ns()
        phase, _, sent = HEADER.unpack_from(sample.payload.to_bytes())
        if phase == END:
            done.set()
            return
        got[phase] += 1
        if phase == PACED:
            latencies.append(now - sent)
        else:
            fl = first_last[FLOOD]
            fl[0] = fl[0] or now
            fl[1] = now

    session = _session(endpoint, tls)
    sub = session.declare_subscriber(KEY, on_sample)
    print("sub: ready", flush=True)
    done.wait(600)
    sub.undeclare()
    session.close()
    lat = np.array(latencies, dtype=np.float64) / 1e3
    f0, f1 = first_last[FLOOD]
    out = {
        "paced_received": got[PACED],
        "flood_received": got[FLOOD],
        "flood_rx_span_s": (f1 - f0) / 1e9 if f0 and f1 else None,
        "lat_us": {q: float(np.percentile(lat, p)) for q, p in (("p50", 50), ("p99", 99))} if lat.size else {},
        "lat_max_us": float(lat.max()) if lat.size else None,
    }
    print("RESULT " + json.dumps(out), flush=True)


def _wait_file(path: Path) -> None:
    while not path.exists():
        time.sleep(0.01)


def worker_pub(endpoint: str, tls: list[str], rate: float, seconds: float, control: Path) -> None:
    """Paced phase once ``control``/paced exists, then flood once ``control``/flood exists (the main process
    reads CPU times between them)."""
    import zenoh

    session = _session(endpoint, tls)
    pub = session.declare_publisher(KEY, congestion_control=zenoh.CongestionControl.BLOCK)
    body = raw_message()
    print("pub: ready", flush=True)
    _wait_file(control / "paced")
    seq = 0
    t0 = time.monotonic()
    n = int(rate * seconds)
    for i in range(n):
        target = t0 + i / rate
        while (now := time.monotonic()) < target:
            time.sleep(min(target - now, 0.0005))
        pub.put(HEADER.pack(PACED, seq, time.monotonic_ns()) + body)
        seq += 1
    print(f"pub: paced {n} done", flush=True)
    _wait_file(control / "flood")
    t1 = time.monotonic()
    sent = 0
    while time.monotonic() - t1 < seconds:
        for _ in range(100):
            pub.put(HEADER.pack(FLOOD, seq, 0) + body)
            seq += 1
        sent += 100
    time.sleep(0.5)
    pub.put(HEADER.pack(END, seq, 0) + body)
    print(f"pub: flood sent {sent} in {time.monotonic() - t1:.3f} s", flush=True)
    time.sleep(0.5)
    pub.undeclare()
    session.close()


def stop_process(p) -> None:
    from imocap.cli._proc import stop_process as stop

    stop(p, 10.0)


def _imocap(*args: str) -> list[str]:
    from imocap.cli._proc import command_argv

    return command_argv(*args)


def _acl_router_config(pki: Path, endpoint: str) -> Path:
    """``imocap acl`` for one site 'bench' whose one member 'bench' is a pipeline (publishes and subscribes)."""
    from imocap.security import acl

    rules = {"sites": {"bench": {"listen": endpoint}}, "users": {"bench": {"role": "pipeline", "site": "bench"}}}
    out = pki / "acl"
    acl.generate(acl.parse({**rules, "certs": str(pki)}, pki), out)
    return out / "router-bench.json5"


def one_round(transport: str, pki: Path, rate: float, seconds: float, control: Path) -> dict:
    """Router, subscriber and publisher for one transport: "tcp", "tls", "tls+acl" (the router's configuration
    from imocap acl: mutual TLS, access control and the refusal log) or "tls+acl-nolog" (the same with
    --no-refusal-log); the round's figures."""
    port = free_port()
    endpoint = f"{transport.split('+')[0]}/127.0.0.1:{port}"
    router_args = ["router", "--listen", endpoint]
    client_tls: list[str] = []
    if transport.startswith("tls+acl"):
        router_args = ["router", "--config", str(_acl_router_config(pki, endpoint))]
        if transport == "tls+acl-nolog":
            router_args.append("--no-refusal-log")
    if transport == "tls":
        site = pki / "sites/bench"
        router_args += ["--tls-ca", str(pki / "ca.pem"), "--tls-cert", str(site / "router.pem")]
        router_args += ["--tls-key", str(site / "router.key")]
    if transport != "tcp":
        client = pki / "clients/bench"
        client_tls = [str(pki / "ca.pem"), str(client / "client.pem"), str(client / "client.key")]
    me = [sys.executable, str(Path(__file__).resolve())]
    tls_args = [a for f in client_tls for a in ("--tls", f)]
    logs: dict[str, list[str]] = {"router": [], "sub": [], "pub": []}
    router = start(_imocap(*router_args), "(ready)", logs["router"])
    procs = [router]
    try:
        sub = start([*me, "--worker", "sub", "--endpoint", endpoint, *tls_args], "sub: ready", logs["sub"])
        procs.append(sub)
        pub = start(
            [*me, "--worker", "pub", "--endpoint", endpoint, *tls_args, "--rate", str(rate), "--seconds", str(seconds)]
            + ["--control", str(control)],
            "pub: ready",
            logs["pub"],
        )
        procs.append(pub)
        time.sleep(0.5)  # the subscription reaches the publisher
        phases = {}
        for phase, marker in (("paced", "pub: paced"), ("flood", "pub: flood sent")):
            c0 = {k: cpu_seconds(p.pid) for k, p in (("router", router), ("sub", sub), ("pub", pub))}
            w0 = time.monotonic()
            (control / phase).touch()
            _wait_line(logs["pub"], marker, pub, timeout=seconds * 4 + 30)
            c1 = {k: cpu_seconds(p.pid) for k, p in (("router", router), ("sub", sub), ("pub", pub))}
            phases[phase] = {"wall_s": time.monotonic() - w0, "cpu_s": {k: c1[k] - c0[k] for k in c0}}
        result = json.loads(_wait_line(logs["sub"], "RESULT ", sub, timeout=30).split("RESULT ", 1)[1])
        flood_line = _wait_line(logs["pub"], "pub: flood sent", pub, timeout=1)
        sent = int(flood_line.split("sent ")[1].split()[0])
    finally:
        for p in reversed(procs):
            stop_process(p)
        for phase in ("paced", "flood"):
            (control / phase).unlink(missing_ok=True)
    span = result["flood_rx_span_s"] or float("nan")
    return {
        "transport": transport,
        "paced_sent": int(rate * seconds),
        "flood_sent": sent,
        **result,
        "flood_msgs_per_s": result["flood_received"] / span,
        "phases": phases,
    }


def _wait_line(log: list[str], text: str, proc, timeout: float) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for line in list(log):
            if text in line:
                return line
        if proc.poll() is not None:
            time.sleep(0.2)
            for line in list(log):
                if text in line:
                    return line
            raise RuntimeError(f"{text!r} never came; the process exited:\n" + "\n".join(log))
        time.sleep(0.02)
    raise RuntimeError(f"no {text!r} within {timeout} s:\n" + "\n".join(log))


def summary(rounds: list[dict]) -> str:
    """A markdown table of every round and the tls/tcp ratios of the medians."""
    rows = [
        "| round | transport | paced: received/sent | p50 µs | p99 µs | max µs | flood msg/s | lost | "
        "flood CPU µs/msg router / pub / sub |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    kinds = len({r["transport"] for r in rounds})
    for i, r in enumerate(rounds):
        ph = r["phases"]
        rows.append(
            f"| {i // kinds + 1} | {r['transport']} | {r['paced_received']}/{r['paced_sent']} | "
            f"{r['lat_us'].get('p50', float('nan')):.0f} | {r['lat_us'].get('p99', float('nan')):.0f} | "
            f"{r['lat_max_us'] or float('nan'):.0f} | {r['flood_msgs_per_s']:,.0f} | "
            f"{r['flood_sent'] - r['flood_received']} | "
            + " / ".join(
                f"{ph['flood']['cpu_s'][k] / max(r['flood_received'], 1) * 1e6:.1f}" for k in ("router", "pub", "sub")
            )
            + " |"
        )
    med = {}
    for t in sorted({r["transport"] for r in rounds}):
        rs = [r for r in rounds if r["transport"] == t]
        med[t] = {
            "p50": float(np.median([r["lat_us"]["p50"] for r in rs])),
            "p99": float(np.median([r["lat_us"]["p99"] for r in rs])),
            "flood": float(np.median([r["flood_msgs_per_s"] for r in rs])),
        }
    rows.append("")
    for t in (t for t in med if t != "tcp"):
        rows.append(
            f"medians, {t}/tcp: "
            + ", ".join(
                f"{name} {med[t][name]:,.0f}/{med['tcp'][name]:,.0f} ({med[t][name] / med['tcp'][name]:.2f}x)"
                for name in ("p50", "p99", "flood")
            )
        )
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=3, help="rounds of each transport, interleaved (default 3)")
    ap.add_argument("--seconds", type=float, default=5.0, help="length of each phase (default 5 s)")
    ap.add_argument("--rate", type=float, default=1200.0, help="paced phase, messages/s (default 1200)")
    ap.add_argument("--json", type=Path, help="also write every round's figures here")
    ap.add_argument(
        "--acl",
        action="store_true",
        help="also tls+acl rounds (imocap acl's router config), with and without the refusal log",
    )
    ap.add_argument("--worker", choices=("sub", "pub"), help=argparse.SUPPRESS)
    ap.add_argument("--endpoint", help=argparse.SUPPRESS)
    ap.add_argument("--tls", action="append", default=[], help=argparse.SUPPRESS)
    ap.add_argument("--control", type=Path, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker == "sub":
        worker_sub(a.endpoint, a.tls)
        return 0
    if a.worker == "pub":
        worker_pub(a.endpoint, a.tls, a.rate, a.seconds, a.control)
        return 0
    if a.rounds < 1 or a.seconds <= 0 or a.rate <= 0:
        ap.error("--rounds must be >= 1, --seconds and --rate > 0")
    from imocap.security import certs

    with tempfile.TemporaryDirectory() as tmp:
        pki = Path(tmp)
        certs.init_ca(pki)
        certs.issue_router(pki, "bench")
        certs.issue_client(pki, "bench")
        rounds = []
        for i in range(a.rounds):
            for transport in ("tcp", "tls", "tls+acl", "tls+acl-nolog") if a.acl else ("tcp", "tls"):
                r = one_round(transport, pki, a.rate, a.seconds, pki)
                print(
                    f"round {i + 1} {transport}: p99 {r['lat_us'].get('p99', float('nan')):.0f} µs, "
                    f"flood {r['flood_msgs_per_s']:,.0f} msg/s",
                    flush=True,
                )
                rounds.append(r)
    print(summary(rounds))
    if a.json:
        a.json.write_text(json.dumps(rounds, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
