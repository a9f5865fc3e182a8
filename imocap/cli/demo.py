"""``imocap demo``: the live pipeline as separate processes with an embedded router.

router → hub-sim (a virtual hub on a pty) → ingest → fusion → anatomy → pose. Each process is a
:class:`ProcessSpec` made by one function of ``PIPELINE`` from the shared :class:`DemoContext` (e.g.
:func:`anatomy_spec`); a later service joins the demo by inserting its function before ingest's.

Processes start in order, each once the previous printed its ready line; their output is shown
prefixed with their name. hub-sim waits for START, which ingest sends when it starts: ingest starts
last, so that every service listens from the subject's first sample on. The anatomy service calibrates
from the I-pose the session starts with (5 s); started after ingest, it missed it on a busy machine
(a fusion replica's start-up took longer than the I-pose) and took a later still moment instead.
Ctrl-C (or ``--seconds``) stops them in reverse order with SIGTERM.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import typer

from imocap.bus.config import DEFAULT_ROUTER
from imocap.cli._proc import command_argv, stop_process
from imocap.cli.errors import CliError


@dataclass
class DemoContext:
    workdir: Path
    router: str  # endpoint, e.g. tcp/127.0.0.1:7447
    subject: str = "demo/s01"
    rate_hz: float = 1000.0
    recording: str | None = None
    motion: str = "clinic_session"
    source_seconds: float = 30.0
    extra: dict = field(default_factory=dict)

    @property
    def pty(self) -> Path:
        return self.workdir / "hub"

    @property
    def ingest_config(self) -> Path:
        return self.workdir / "ingest.json5"


@dataclass
class ProcessSpec:
    name: str
    argv: list[str]
    ready: str | None = None  # text in its output that says it is ready
    ready_timeout_s: float = 60.0
    env: dict[str, str] = field(default_factory=dict)


def router_spec(ctx: DemoContext) -> ProcessSpec:
    return ProcessSpec("router", command_argv("router", "--listen", ctx.router), ready="(ready)")


def hubsim_spec(ctx: DemoContext) -> ProcessSpec:
    argv = command_argv(
        "hub-sim",
        "--pty",
        ctx.pty,
        "--rate",
        f"{ctx.rate_hz:g}",
        "--wait-start",
        "--subject",
        ctx.subject,
        "--write-ingest-config",
        ctx.ingest_config,
    )
    argv += (
        ["--recording", ctx.recording]
        if ctx.recording
        else ["--motion", ctx.motion, "--source-seconds", f"{ctx.source_seconds:g}"]
    )
    return ProcessSpec("hub-sim", argv, ready=" nodes at ", ready_timeout_s=300.0)


def ingest_spec(ctx: DemoContext) -> ProcessSpec:
    argv = command_argv("ingest", "--config", ctx.ingest_config, "--port", ctx.pty, "--router", ctx.router)
    return ProcessSpec("ingest", argv, ready="ingest: publishing")


def fusion_spec(ctx: DemoContext) -> ProcessSpec:
    """One fusion replica for every sensor (``--shard 0/1``), checkpoints in the demo's folder."""
    argv = command_argv("fusion", "serve", "--router", ctx.router, "--state-dir", ctx.workdir / "fusion-state")
    # ready once its filter is loaded: on a cold numba cache it compiles first (~50-90 s of CPU)
    return ProcessSpec("fusion", argv, ready="fusion: shard", ready_timeout_s=300.0)


def anatomy_spec(ctx: DemoContext) -> ProcessSpec:
    """One anatomy replica that calibrates the subject from its first still I-pose (kept in the demo's folder)."""
    argv = command_argv("anatomy", "serve", "--router", ctx.router, "--state-dir", ctx.workdir / "anatomy-state")
    return ProcessSpec("anatomy", argv, ready="anatomy: shard")


def pose_spec(ctx: DemoContext) -> ProcessSpec:
    """One pose replica with the shipped model (MC dropout, sliding window)."""
    return ProcessSpec("pose", command_argv("pose", "serve", "--router", ctx.router), ready="pose: shard")


def store_spec(ctx: DemoContext) -> ProcessSpec:
    """The store: every mocap/** message into MCAP files under the demo's recordings folder."""
    folder = ctx.extra.setdefault("recordings", ctx.workdir / "recordings")
    argv = command_argv("store", "serve", "--router", ctx.router, "--dir", folder, "--session-gap-s", "3600")
    return ProcessSpec("store", argv, ready="store: recording")


def dashboard_spec(ctx: DemoContext) -> ProcessSpec:
    """The dashboard on loopback (127.0.0.1:8770, or a free port when that one is taken)."""
    listen = ctx.extra.setdefault("dashboard", _free_endpoint("tcp/127.0.0.1:8770").removeprefix("tcp/"))
    argv = command_argv("dashboard", "--router", ctx.router, "--listen", listen)
    return ProcessSpec("dashboard", argv, ready="dashboard: serving")


#: The demo's processes, in start order; ingest is last (the hub streams from its START on). Later services
#: insert their spec function before ``ingest_spec``.
PIPELINE: list[Callable[[DemoContext], ProcessSpec]] = [
    router_spec,
    hubsim_spec,
    fusion_spec,
    anatomy_spec,
    pose_spec,
    store_spec,
    dashboard_spec,
    ingest_spec,
]


def _imocap_command() -> str:
    """How the user's shell reaches this imocap: 'imocap' when it is on PATH, else its full path."""
    here = Path(sys.argv[0]).resolve() if sys.argv and sys.argv[0] else None
    found = shutil.which("imocap")
    if found and (here is None or Path(found).resolve() == here):
        return "imocap"
    venv = Path(sys.executable).parent / "imocap"
    return str(venv) if venv.exists() else "imocap"


class Child:
    """A started process whose merged output is printed with a prefix and scanned for its ready text."""

    def __init__(self, spec: ProcessSpec, out=sys.stdout) -> None:
        self.spec = spec
        env = {**os.environ, "PYTHONUNBUFFERED": "1", **spec.env}
        self.proc = subprocess.Popen(
            spec.argv,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=env,
            start_new_session=True,
            text=True,
            bufsize=1,
        )
        self.ready = threading.Event()
        self._out = out
        self._thread = threading.Thread(target=self._pump, daemon=True)
        self._thread.start()

    def _pump(self) -> None:
        for line in self.proc.stdout:
            if self.spec.ready and self.spec.ready in line:
                self.ready.set()
            try:
                print(f"[{self.spec.name}] {line.rstrip()}", file=self._out, flush=True)
            except (BrokenPipeError, ValueError):
                pass

    def wait_ready(self) -> None:
        if self.spec.ready is None:
            return
        t0 = time.monotonic()
        while not self.ready.wait(0.1):
            if self.proc.poll() is not None:
                raise CliError(f"demo: {self.spec.name} exited with status {self.proc.returncode} before it was ready")
            if time.monotonic() - t0 > self.spec.ready_timeout_s:
                raise CliError(f"demo: {self.spec.name} was not ready within {self.spec.ready_timeout_s:g} s")

    def stop(self, timeout: float = 5.0) -> int:
        rc = stop_process(self.proc, timeout)
        self._thread.join(timeout=1.0)
        return rc


def _free_endpoint(preferred: str) -> str:
    host, _, port = preferred.removeprefix("tcp/").rpartition(":")
    with socket.socket() as s:
        try:
            s.bind((host, int(port)))
            return preferred
        except OSError:
            s.bind((host, 0))
            return f"tcp/{host}:{s.getsockname()[1]}"


def run_demo(ctx: DemoContext, seconds: float | None, pipeline=None, out=sys.stdout) -> int:
    """Start every process of ``pipeline`` (default PIPELINE), wait for Ctrl-C or ``seconds``, stop them."""
    children: list[Child] = []
    stop = threading.Event()
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    status = 0
    try:
        for make in pipeline or PIPELINE:
            if stop.is_set():
                break
            child = Child(make(ctx), out)
            children.append(child)
            child.wait_ready()
        if not stop.is_set():
            at = "" if ctx.router == DEFAULT_ROUTER else f" --router {ctx.router}"
            cmd = _imocap_command()
            print(
                f"demo: running ({', '.join(c.spec.name for c in children)}). Watch it from another terminal:\n"
                f"    {cmd} echo 'mocap/**/pose'{at}      # live poses with sigma\n"
                f"    {cmd} echo 'mocap/**'{at}           # everything\n"
                f"    {cmd} echo 'imocap/status/**'{at}"
                + (
                    f"\ndemo: dashboard at http://{ctx.extra['dashboard']}/ (open it in a browser)"
                    if "dashboard" in ctx.extra
                    else ""
                )
                + "\n"
                + ("demo: Ctrl-C stops it" if seconds is None else f"demo: stopping in {seconds:g} s"),
                file=out,
                flush=True,
            )
        deadline = None if seconds is None else time.monotonic() + seconds
        while not stop.wait(0.2):
            if deadline is not None and time.monotonic() >= deadline:
                break
            dead = [c for c in children if c.proc.poll() is not None]
            if dead:
                print(f"demo: {dead[0].spec.name} exited with status {dead[0].proc.returncode}; stopping", file=out)
                status = 1
                break
    except CliError as e:
        print(f"demo: {e}".replace("demo: demo: ", "demo: "), file=out, flush=True)
        status = 1
    finally:
        for c in reversed(children):
            c.stop()
        for s, h in old.items():
            signal.signal(s, h)
    print("demo: stopped", file=out, flush=True)
    return status


def demo(
    seconds: float = typer.Option(None, "--seconds", help="Run this long, then stop (default: until Ctrl-C)."),
    router: str = typer.Option(
        DEFAULT_ROUTER, "--router", help="Endpoint of the embedded router (a free port if busy)."
    ),
    subject: str = typer.Option("demo/s01", "--subject", help="Subject id '<site>/<person>'."),
    rate: float = typer.Option(1000.0, "--rate", help="Hub frame rate, Hz."),
    recording: str = typer.Option(None, "--recording", help="Play this recording instead of the procedural subject."),
    motion: str = typer.Option(
        "clinic_session", "--motion", help="Procedural motion of the virtual subject (it starts with an I-pose)."
    ),
    workdir: str = typer.Option(None, "--workdir", help="Folder for the pty link and configs (default: a temp dir)."),
) -> None:
    """Run the live demo as processes: router, hub-sim on a pty, ingest, fusion, anatomy, pose, store, dashboard."""
    from imocap.bus import keys

    try:
        keys.validate_subject(subject)
    except keys.BadKey as e:
        raise CliError(str(e)) from None
    tmp = None if workdir else tempfile.mkdtemp(prefix="imocap-demo-")
    wd = Path(workdir or tmp)
    wd.mkdir(parents=True, exist_ok=True)
    try:
        ctx = DemoContext(wd, _free_endpoint(router), subject, rate, recording, motion)
        # recordings outlive a temporary workdir: they go to the store's default folder then
        ctx.extra["recordings"] = wd / "recordings" if workdir else _demo_recordings()
        status = run_demo(ctx, seconds)
        _say_recording(ctx.extra["recordings"])
    finally:
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)
    if status:
        raise typer.Exit(status)


def _demo_recordings() -> Path:
    from services.store.config import default_dir

    return default_dir() / "demo"


def _say_recording(folder: Path) -> None:
    files = sorted(Path(folder).rglob("*.mcap"), key=lambda p: p.stat().st_mtime) if Path(folder).is_dir() else []
    if files:
        cmd = _imocap_command()
        print(
            f"demo: recorded {files[-1]}\n"
            f"    open it in Foxglove (File → Open local file), or: {cmd} store info {files[-1]}\n"
            f"    {cmd} export {files[-1]} --format csv --out {Path(folder) / 'export'}",
            flush=True,
        )


def register(app: typer.Typer) -> None:
    app.command("demo")(demo)
