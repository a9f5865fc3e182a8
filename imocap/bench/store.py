"""Store throughput: sustained messages/s, MB/s and CPU with zero loss at the load of N subjects.

Starts a router, one store (writing into a temporary folder, fsync at each flush as by default) and
``procs`` publisher processes (:mod:`imocap.bench.store_load`) that share the N subjects: per subject
6 sensors × raw and orientation at 100 Hz in 10-sample batches, segments, joints and pose at 60 Hz (one
frame a message) and an Event a second — 301 messages/s a subject. After ``seconds`` of publishing it
waits until the store has written everything (or 30 s), stops it, reads every file back with the mcap
library and counts the messages per key against what was published. Reported: the published rate
(messages/s, MB/s of payload), the store's CPU (utime + stime of its process over the run, as a
share of one core), loss (published − stored), duplicates, how long the store took to catch up after the
publishers stopped, and the bytes on disk (zstd).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

from imocap.cli._proc import command_argv


def _cpu_s(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Child:
    def __init__(self, argv: list[str], log: Path) -> None:
        self.log = open(log, "w")  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(argv, stdout=self.log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)

    def wait_for(self, text: str, path: Path, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while text not in path.read_text():
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"bench store: no {text!r} from {self.proc.args[3:6]}:\n{path.read_text()[-2000:]}")
            time.sleep(0.1)

    def stop(self) -> int:
        from imocap.cli._proc import stop_process

        rc = stop_process(self.proc, 30.0)
        self.log.close()
        return rc


def run(subjects: int, seconds: float, *, procs: int = 2, cache: int = 300, fsync: bool = True, workdir=None) -> dict:
    """One run; returns its figures (see the module docstring)."""
    tmp = Path(workdir or tempfile.mkdtemp(prefix="imocap-bench-store-"))
    tmp.mkdir(parents=True, exist_ok=True)
    ep = f"tcp/127.0.0.1:{_free_port()}"
    router = _Child(command_argv("router", "--listen", ep), tmp / "router.log")
    children = [router]
    try:
        router.wait_for("(ready)", tmp / "router.log")
        rec = tmp / "rec"
        argv = command_argv("store", "serve", "--dir", rec, "--router", ep, "--" + ("" if fsync else "no-") + "fsync")
        store = _Child(argv, tmp / "store.log")
        children.append(store)
        store.wait_for("store: recording", tmp / "store.log")
        status: dict = {}
        watcher = _StatusWatcher(ep)
        names = [f"bench/s{i:03d}" for i in range(subjects)]
        loads = []
        for k in range(procs):
            mine = names[k::procs]
            if not mine:
                continue
            report = tmp / f"load-{k}.json"
            cmd = [sys.executable, "-m", "imocap.bench.store_load", "--router", ep, "--subjects", ",".join(mine)]
            cmd += ["--seconds", f"{seconds:g}", "--cache", str(cache), "--report", str(report), "--counts-only"]
            cmd += ["--linger-s", "120"]  # until stopped: caches up and transmit queues drained
            child = _Child(cmd, tmp / f"load-{k}.log")
            children.append(child)
            loads.append((child, report))
        for k, (child, _) in enumerate(loads):
            child.wait_for("store-load: publishing", tmp / f"load-{k}.log")
        cpu0, t0 = _cpu_s(store.proc.pid), time.monotonic()
        for _, r in loads:  # written when the publishing ends (the publishers then linger)
            deadline = time.monotonic() + seconds + 120
            while not r.exists() and time.monotonic() < deadline:
                time.sleep(0.1)
        t_pub_end = time.monotonic()
        reports = [json.loads(r.read_text()) for _, r in loads]
        published = sum(r["messages"] for r in reports)
        # the store has caught up when the count it received reaches what was published
        caught_up = None
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            status = watcher.latest()
            if status and status.get("messages_in", 0) >= published:
                caught_up = time.monotonic() - t_pub_end
                break
            time.sleep(0.2)
        cpu1, t1 = _cpu_s(store.proc.pid), time.monotonic()
        watcher.close()
        store.stop()
        for child, _ in loads:
            child.stop()
        counts = _stored_counts(rec)
        want = Counter()
        for r in reports:
            want.update(r["counts"])
        lost = sum(max(0, n - counts.get(k, 0)) for k, n in want.items())
        extra = sum(max(0, counts.get(k, 0) - n) for k, n in want.items())
        pub_s = max(r["seconds"] for r in reports)
        disk = sum(f.stat().st_size for f in rec.rglob("*.mcap"))
        payload = sum(r["bytes"] for r in reports)
        return {
            "subjects": subjects,
            "seconds": round(pub_s, 2),
            "published": published,
            "messages_per_s": round(published / pub_s),
            "payload_mb_per_s": round(payload / pub_s / 1e6, 2),
            "store_cpu_core": round((cpu1 - cpu0) / (t1 - t0), 3),
            "store_cpu_us_per_message": round((cpu1 - cpu0) / max(published, 1) * 1e6, 1),
            "publisher_cpu_s": round(sum(r["cpu_s"] for r in reports), 1),
            "stored": sum(counts.get(k, 0) for k in want),
            "lost": lost,
            "duplicates": extra,
            "caught_up_s": None if caught_up is None else round(caught_up, 2),
            "disk_mb": round(disk / 1e6, 1),
            "compression": round(payload / max(disk, 1), 2),
            "fsync": fsync,
            "store_counters": {k: v for k, v in (status or {}).items() if k in ("messages_missed", "write_errors")},
        }
    finally:
        for c in reversed(children):
            try:
                c.stop()
            except Exception:  # noqa: BLE001
                pass
        if workdir is None:
            import shutil

            shutil.rmtree(tmp, ignore_errors=True)


def _stored_counts(rec: Path) -> Counter:
    """Messages per topic in every recording (from the summary; a file without one is scanned)."""
    from mcap.reader import make_reader

    from imocap.core.store.mcap_file import scan

    out: Counter = Counter()
    for f in rec.rglob("*.mcap"):
        with open(f, "rb") as fh:
            s = make_reader(fh).get_summary()
        if s is None or s.statistics is None:
            scan(f, lambda ch, m: out.update([ch.topic]))
            continue
        for cid, n in s.statistics.channel_message_counts.items():
            out[s.channels[cid].topic] += n
    return out


class _StatusWatcher:
    """The store's latest status counters, from imocap/status/store/**."""

    def __init__(self, endpoint: str) -> None:
        from imocap.bus.config import BusConfig
        from imocap.bus.session import open_session

        self._session = open_session(BusConfig(connect=(endpoint,), open_timeout_s=10.0), who="bench-store")
        self._lock = threading.Lock()
        self._last: dict = {}
        self._sub = self._session.declare_subscriber("imocap/status/store/**", self._on)

    def _on(self, sample) -> None:
        from imocap.bus.codec import Status

        st = Status.FromString(sample.payload.to_bytes())
        with self._lock:
            self._last = dict(st.counters)

    def latest(self) -> dict:
        with self._lock:
            return dict(self._last)

    def close(self) -> None:
        self._sub.undeclare()
        self._session.close()


def main(subjects: list[int], seconds: float, procs: int, cache: int, fsync: bool) -> list[dict]:
    rows = []
    print(
        "| subjects | messages/s | payload MB/s | store CPU (cores) | CPU µs/message | stored / published | lost | "
        "duplicates | caught up after | disk MB (zstd ratio) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for n in subjects:
        r = run(n, seconds, procs=procs, cache=cache, fsync=fsync)
        rows.append(r)
        up = "—" if r["caught_up_s"] is None else f"{r['caught_up_s']:.1f} s"
        print(
            f"| {n} | {r['messages_per_s']:,} | {r['payload_mb_per_s']:.1f} | {r['store_cpu_core']:.2f} | "
            f"{r['store_cpu_us_per_message']:.0f} | "
            f"{r['stored']:,} / {r['published']:,} | {r['lost']} | {r['duplicates']} | {up} | "
            f"{r['disk_mb']} ({r['compression']}×) |",
            flush=True,
        )
    print(json.dumps(rows))
    return rows
