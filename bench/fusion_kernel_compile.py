"""Cold compile time of the EKF#2 kernel: the first run_block call with an empty numba cache.

Runs a fresh process per kernel with NUMBA_CACHE_DIR set to an empty temporary folder and reports
its wall and CPU time for the first call (5 samples, one sensor: almost all of it is compiling).
A kernel is this working tree's imocap/core/fusion/ekf2.py or the one at a git revision.

    .venv/bin/python bench/fusion_kernel_compile.py [--rev 4977104]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = """
import importlib.util, sys, time
import numpy as np
from imocap.core.fusion.state import Ekf2State
path = sys.argv[1]
spec = importlib.util.spec_from_file_location("ekf2_compile_probe", path)
mod = importlib.util.module_from_spec(spec)
sys.modules[spec.name] = mod
spec.loader.exec_module(mod)
g = np.zeros((5, 1, 3)); a = np.zeros((5, 1, 3)); a[..., 2] = 9.81; m = np.full((5, 1, 3), 30.0)
t0, c0 = time.perf_counter(), time.process_time()
mod.run_block(Ekf2State.initial(1, 100.0), g, a, m)
print(f"{time.perf_counter() - t0:.1f} {time.process_time() - c0:.1f}")
"""


def cold_compile(kernel: Path) -> tuple[float, float]:
    """(wall s, CPU s) of the first call of ``kernel``'s run_block in a fresh process and cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        out = subprocess.run(
            [sys.executable, "-c", CHILD, str(kernel)], cwd=ROOT, env=env, check=True, capture_output=True, text=True
        ).stdout.split()
    return float(out[0]), float(out[1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rev", help="also compile the kernel at this git revision (run first)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        kernels = {}
        if args.rev:
            src = subprocess.run(
                ["git", "show", f"{args.rev}:imocap/core/fusion/ekf2.py"],
                cwd=ROOT,
                check=True,
                capture_output=True,
                text=True,
            ).stdout
            kernels[args.rev] = Path(tmp) / "ekf2_at_rev.py"
            kernels[args.rev].write_text(src)
        kernels["working tree"] = ROOT / "imocap" / "core" / "fusion" / "ekf2.py"
        for name, path in kernels.items():
            wall, cpu = cold_compile(path)
            print(f"{name}: first call with a cold cache {wall:.1f} s wall, {cpu:.1f} s CPU")
    print(f"1-min load average at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
