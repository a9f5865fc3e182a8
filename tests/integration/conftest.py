"""Shared fixtures of the integration tests: real processes, a real router, a bus client, recordings.

    def test_something(router, processes, bus_session, tmp_path):
        ing = processes.start("ingest", "ingest", "--port", ..., "--router", router.endpoint)
        ing.wait_for("ingest: publishing")
        got = Collector(bus_session, "mocap/**")          # lossless subscriber, decodes by key
        got.wait(lambda c: c.n_samples() >= 100, timeout=10)

``processes.start(name, *imocap_args)`` runs ``imocap <args>`` as a child (this interpreter, no
PATH needed); every child is stopped with SIGTERM (then SIGKILL) at teardown, newest first, and
its output is shown when a test fails. ``router`` listens on a free loopback port.
"""

from __future__ import annotations

import os
import re
import socket
import subprocess
import threading
import time
from collections import defaultdict
from dataclasses import dataclass

import numpy as np
import pytest

from imocap.cli._proc import command_argv, stop_process

SENSORS = ("left_wrist", "right_wrist", "left_lower_leg", "right_lower_leg", "head", "pelvis")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Proc:
    """A child process with its merged stdout/stderr collected line by line."""

    def __init__(self, name: str, argv: list[str], env: dict[str, str] | None = None) -> None:
        self.name = name
        self.argv = argv
        self.lines: list[str] = []
        self._cond = threading.Condition()
        self.proc = subprocess.Popen(
            argv,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            text=True,
            bufsize=1,
            start_new_session=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})},
        )
        self._thread = threading.Thread(target=self._pump, daemon=True)
        self._thread.start()

    def _pump(self) -> None:
        for line in self.proc.stdout:
            with self._cond:
                self.lines.append(line.rstrip("\n"))
                self._cond.notify_all()
        with self._cond:
            self._cond.notify_all()

    @property
    def output(self) -> str:
        with self._cond:
            return "\n".join(self.lines)

    def wait_for(self, pattern: str, timeout: float = 30.0) -> re.Match:
        """The first output line matching ``pattern`` (a regex); fails with the output on timeout or exit."""
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout
        seen = 0
        with self._cond:
            while True:
                for line in self.lines[seen:]:
                    m = rx.search(line)
                    if m:
                        return m
                seen = len(self.lines)
                if self.proc.poll() is not None and not self._thread.is_alive():
                    raise AssertionError(
                        f"{self.name} exited ({self.proc.returncode}) before {pattern!r}:\n{self.output_unlocked()}"
                    )
                left = deadline - time.monotonic()
                if left <= 0:
                    raise AssertionError(f"{self.name}: no {pattern!r} within {timeout} s:\n{self.output_unlocked()}")
                self._cond.wait(min(left, 0.2))

    def output_unlocked(self) -> str:
        return "\n".join(self.lines)

    def wait(self, timeout: float = 30.0) -> int:
        rc = self.proc.wait(timeout)
        self._thread.join(timeout=2.0)
        return rc

    def terminate(self, timeout: float = 10.0) -> int:
        rc = stop_process(self.proc, timeout)
        self._thread.join(timeout=2.0)
        return rc


class Processes:
    def __init__(self) -> None:
        self.started: list[Proc] = []

    def start(self, name: str, *args: str, env: dict[str, str] | None = None) -> Proc:
        p = Proc(name, command_argv(*args), env)
        self.started.append(p)
        return p

    def hub_sim(
        self, recording, port_args, rate_hz: float, *extra: str, seconds: float | None = None, report=None
    ) -> Proc:
        """``imocap hub-sim`` playing ``recording`` on ``port_args`` (e.g. ``("--pty", path)``) at
        rate_hz, waiting for START; ``extra``: more hub-sim flags (faults, --nodes, --unplug)."""
        args = ["--recording", str(recording), *port_args, "--rate", f"{rate_hz:g}", "--wait-start"]
        if seconds is not None:
            args += ["--seconds", f"{seconds:g}"]
        if report is not None:
            args += ["--report", str(report)]
        return self.start("hub-sim", "hub-sim", *args, *extra)

    def stop_all(self) -> None:
        for p in reversed(self.started):
            p.terminate()


@pytest.fixture
def processes(request):
    ps = Processes()
    yield ps
    ps.stop_all()
    if request.node.rep_call.failed if hasattr(request.node, "rep_call") else False:
        for p in ps.started:
            print(f"----- {p.name} ({' '.join(p.argv[3:])}) rc={p.proc.returncode}\n{p.output}")


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    setattr(item, "rep_" + rep.when, rep)


@dataclass
class Router:
    endpoint: str
    port: int
    proc: Proc

    @property
    def env(self) -> dict[str, str]:
        return {"IMOCAP_ROUTER": self.endpoint}


def start_router(processes: Processes, port: int | None = None) -> Router:
    port = port or free_port()
    ep = f"tcp/127.0.0.1:{port}"
    proc = processes.start("router", "router", "--listen", ep)
    proc.wait_for(r"\(ready\)", timeout=30)
    return Router(ep, port, proc)


@pytest.fixture
def router(processes) -> Router:
    """A real ``imocap router`` process on a free loopback port, ready."""
    return start_router(processes)


@pytest.fixture
def bus_session(router):
    """A client session of the test process itself, closed at teardown."""
    from imocap.bus.config import BusConfig
    from imocap.bus.session import open_session

    s = open_session(BusConfig(connect=(router.endpoint,), open_timeout_s=10.0), who="test")
    yield s
    s.close()


def _per_sensor(bundle_key: str, batches: list) -> list[tuple[str, object]]:
    """A bundle's batches with the per-sensor key each would have alone."""
    from imocap.bus import keys

    return [(keys.batch_key(bundle_key, b.sensor), b) for b in batches]


class Collector:
    """Lossless subscriber that decodes every message by key and keeps them per key, with the zenoh
    session id that sent each (``sent_by``, in arrival order; ``sources``: the set per key). A bundle's
    batches are kept under their sensors' own keys (``.../imu/<sensor>/raw``), in order; ``bundles``
    counts the bundles received."""

    def __init__(self, session, keyexpr: str, lossless: bool = True) -> None:
        from imocap.bus.lossless import declare_lossless_subscriber

        self.messages: dict[str, list] = defaultdict(list)
        self.sources: dict[str, set[str]] = defaultdict(set)
        self.sent_by: dict[str, list[str]] = defaultdict(list)
        self.errors: list[str] = []
        self.misses = 0
        self.bundles = 0
        self._lock = threading.Lock()
        if lossless:
            self.sub, self.listener = declare_lossless_subscriber(session, keyexpr, self._on, on_miss=self._miss)
        else:
            self.sub = session.declare_subscriber(keyexpr, self._on)

    def _on(self, sample) -> None:
        from imocap.bus import codec

        key = str(sample.key_expr)
        try:
            m = codec.decode(key, sample.payload.to_bytes())
        except Exception as e:  # noqa: BLE001
            with self._lock:
                self.errors.append(f"{key}: {e}")
            return
        src = sample.source_info
        zid = str(src.source_id.zid) if src is not None and src.source_id is not None else "?"
        items = _per_sensor(key, m) if isinstance(m, list) else [(key, m)]
        with self._lock:
            self.bundles += isinstance(m, list)
            for k, one in items:
                self.messages[k].append(one)
                self.sources[k].add(zid)
                self.sent_by[k].append(zid)

    def _miss(self, miss) -> None:
        with self._lock:
            self.misses += miss.nb

    def n_samples(self) -> int:
        with self._lock:
            return sum(len(m) for ms in self.messages.values() for m in ms)

    def snapshot(self) -> dict[str, list]:
        with self._lock:
            return {k: list(v) for k, v in self.messages.items()}

    def wait(self, predicate, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate(self):
                return True
            time.sleep(0.05)
        return predicate(self)


def make_recording(seconds: float = 2.0, rate_hz: float = 1000.0, sensors=SENSORS, seed: int = 0):
    """Smooth analytic signals of S sensors (within every part's range) as a Recording."""
    from imocap.core.recording import Recording

    T = int(round(seconds * rate_hz))
    S = len(sensors)
    t = np.arange(T) / rate_hz
    rng = np.random.default_rng(seed)
    ph = rng.uniform(0, 2 * np.pi, (1, S, 3))
    acc = 3.0 * np.sin(2 * np.pi * 1.3 * t[:, None, None] + ph)
    acc[..., 2] += 9.81
    gyr = 2.0 * np.cos(2 * np.pi * 0.7 * t[:, None, None] + ph)
    mag = np.array([20.0, 5.0, -40.0]) + 3.0 * np.sin(2 * np.pi * 0.2 * t[:, None, None] + ph)
    temp = 30.0 + 0.5 * np.sin(2 * np.pi * 0.05 * t)[:, None] * np.ones(S)
    return Recording(
        t_ns=np.round(t * 1e9).astype(np.int64),
        sensors=list(sensors),
        acc=acc,
        gyr=gyr,
        mag=mag,
        temp=temp,
        rate_hz=rate_hz,
    )


@pytest.fixture
def recording_file(tmp_path):
    """``recording_file(seconds=2, rate_hz=1000, sensors=...)`` → path of a saved analytic Recording."""

    def make(**kw) -> str:
        path = tmp_path / f"rec-{len(list(tmp_path.glob('rec-*.npz')))}.npz"
        make_recording(**kw).save(path)
        return str(path)

    return make


@pytest.fixture
def collector(bus_session):
    """``collector(keyexpr, lossless=True)`` → a :class:`Collector` on the test's own session."""
    return lambda keyexpr, lossless=True: Collector(bus_session, keyexpr, lossless)


@pytest.fixture
def make_router(processes):
    """``make_router(port=None)`` starts another router (e.g. late, or on a port chosen in advance)."""
    return lambda port=None: start_router(processes, port)


@pytest.fixture
def port_number():
    """A free loopback TCP port number."""
    return free_port()
