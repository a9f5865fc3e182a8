"""CPU of N successive ``imocap`` main() calls in one process, as the test suite makes them (a usage error each).

    .venv/bin/python bench/cli_main_calls.py 40

Prints the first, second and last call's CPU seconds, the total, and how many commands and groups the app holds
afterwards (registered once per process: 11 and 13; before f2aa881 every call registered them again).
"""

from __future__ import annotations

import contextlib
import io
import resource
import sys


def cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def main(argv: list[str]) -> int:
    n = int(argv[0]) if argv else 40
    from imocap.cli.main import app
    from imocap.cli.main import main as imocap_main

    took = []
    for _ in range(n):
        c = cpu_s()
        with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
            imocap_main(["pose", "run", "-i", "/nonexistent.npz", "-o", "/tmp/x.npz"])
        took.append(cpu_s() - c)
    print(
        f"call 1 {took[0]:.2f} s, call 2 {took[1]:.3f} s, call {n} {took[-1]:.3f} s CPU; {n} calls {sum(took):.1f} s "
        f"CPU; commands registered {len(app.registered_commands)}, groups {len(app.registered_groups)}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
