"""pytest plugin: wall and CPU seconds of every test, for a suite-time table that survives a loaded machine.

    CPU_LOG=/tmp/cpu.jsonl PYTHONPATH=bench .venv/bin/pytest -p pytest_cpu [-n 2 --dist loadfile] [paths]

Appends one JSON line per test to $CPU_LOG: {"id", "wall", "cpu", "load"} — wall and CPU of setup + call + teardown;
CPU is this process's and its children's that were waited for (a child reaped later, e.g. by the next Popen, is
counted in the test that reaped it); load: the 1-minute load average at its end. A line "SESSION" per process
(each xdist worker writes its own) has the whole run's.
"""

from __future__ import annotations

import json
import os
import resource
import time

import pytest


def _cpu_s() -> float:
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _write(test_id: str, wall: float, cpu: float) -> None:
    with open(os.environ["CPU_LOG"], "a") as f:
        f.write(json.dumps({"id": test_id, "wall": wall, "cpu": cpu, "load": os.getloadavg()[0]}) + "\n")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    wall0, cpu0 = time.monotonic(), _cpu_s()
    yield
    _write(item.nodeid, time.monotonic() - wall0, _cpu_s() - cpu0)


def pytest_sessionstart(session):
    session.config._cpu_start = (time.monotonic(), _cpu_s())


def pytest_sessionfinish(session):
    wall0, cpu0 = session.config._cpu_start
    _write("SESSION", time.monotonic() - wall0, _cpu_s() - cpu0)
