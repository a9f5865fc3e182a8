"""Helpers the live benchmarks share: a free TCP port, a child process started until its ready line, its CPU time."""

from __future__ import annotations

import os
import socket
import subprocess
import threading
import time
from pathlib import Path


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(
    argv: list[str],
    ready: str,
    log: list[str],
    *,
    env: dict[str, str] | None = None,
    cwd: Path | None = None,
    timeout_s: float = 60.0,
    nice: int = 0,
) -> subprocess.Popen:
    """Start ``argv`` (stdout and stderr joined into ``log``, one line each) and return once a line contains
    ``ready``; RuntimeError with the log when it exits or takes longer than ``timeout_s``. ``nice``: the
    process's niceness increment (negative, as root, shields a measured process from other work's load)."""
    p = subprocess.Popen(
        argv,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        bufsize=1,
        env={**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})},
        cwd=cwd,
        start_new_session=True,
        preexec_fn=(lambda: os.nice(nice)) if nice else None,
    )
    deadline = time.monotonic() + timeout_s
    for line in p.stdout:
        log.append(line.rstrip())
        if ready in line:
            break
        if time.monotonic() > deadline:
            break
    else:
        raise RuntimeError(f"{argv[3:]} exited before {ready!r}: " + "\n".join(log[-20:]))
    if ready not in log[-1]:
        raise RuntimeError(f"{argv[3:]} not ready within {timeout_s:g} s: " + "\n".join(log[-20:]))
    threading.Thread(target=lambda: [log.append(x.rstrip()) for x in p.stdout], daemon=True).start()
    return p


def cpu_seconds(pid: int) -> float:
    """utime + stime of process ``pid`` (all its threads), s, from /proc/<pid>/stat."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def cpu_seconds_by_thread(pid: int) -> dict[str, float]:
    """utime + stime of each thread of ``pid`` by thread name (threads of one name summed), s."""
    out: dict[str, float] = {}
    tick = os.sysconf("SC_CLK_TCK")
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            text = (task / "stat").read_text()
        except OSError:  # the thread ended
            continue
        name = text[text.index("(") + 1 : text.rindex(")")]
        fields = text.rsplit(")", 1)[1].split()
        out[name] = out.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / tick
    return out


def tree_from_argv(argv: list[str], default: Path) -> Path:
    """The checkout whose code a bench runs: ``--tree PATH`` (or ``--tree=PATH``) in ``argv``, else ``default``;
    read before anything imports imocap, so that the bench can put it first on sys.path."""
    for i, a in enumerate(argv):
        if a == "--tree" and i + 1 < len(argv):
            return Path(argv[i + 1]).resolve()
        if a.startswith("--tree="):
            return Path(a.split("=", 1)[1]).resolve()
    return default
