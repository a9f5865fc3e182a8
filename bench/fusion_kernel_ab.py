"""A/B speed of the EKF#2 fast path: this working tree's kernel against the one at a git revision.

Run-to-run variation on the shared VM (±20 %) is larger than most kernel changes, so separate
`imocap bench fusion-speed` runs cannot tell them apart; this compiles both kernels in one process
and interleaves them, round by round, on the same signals (BROAD trial 21, pinned to one core):
1 stream, 60 streams batched, and 1 stream with the field at half the gyro rate (the hub default).
``--kernel`` adds a scratch copy of ekf2.py (a patched revision); its numba cache stays beside it,
so a second run does not compile it again (a ``--rev`` kernel is compiled in every run).

    .venv/bin/python bench/fusion_kernel_ab.py [--rev HEAD~1] [--kernel /tmp/ekf2_x.py] [--rounds 7]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
from converge_probe import load_engine

from imocap.bench.broad import load_trials
from imocap.core.fusion.ekf2 import run_block
from imocap.core.fusion.state import Ekf2State

ROOT = Path(__file__).resolve().parents[1]


def kernel_at(rev: str, tmp: Path):
    """run_block of imocap/core/fusion/ekf2.py as it was at ``rev``."""
    src = subprocess.run(
        ["git", "show", f"{rev}:imocap/core/fusion/ekf2.py"], cwd=ROOT, check=True, capture_output=True, text=True
    ).stdout
    path = tmp / "ekf2_at_rev.py"
    path.write_text(src)
    return load_engine(path)


def signals(streams: int = 60) -> tuple[dict[str, tuple], float]:
    tr = load_trials(only=["21"])[0]
    g, a, m = tr.gyr[:, None], tr.acc[:, None], tr.mag[:, None]
    half = m.copy()
    half[1::2] = np.nan
    n = len(g) // 10
    rng = np.random.default_rng(1)
    many = tuple(
        x[:n, None] + rng.normal(0, s, (n, streams, 3)) for x, s in ((tr.gyr, 1e-3), (tr.acc, 0.02), (tr.mag, 0.3))
    )
    return {"1 stream": (g, a, m), f"{streams} streams": many, "1 stream, field at half rate": (g, a, half)}, tr.rate_hz


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rev", help="git revision of a B kernel (default HEAD~1 unless --kernel is given)")
    ap.add_argument("--kernel", type=Path, action="append", default=[], metavar="PY", help="a kernel file (repeatable)")
    ap.add_argument("--rounds", type=int, default=7, help="interleaved rounds (best and median reported)")
    args = ap.parse_args()
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    cases, rate = signals()
    with tempfile.TemporaryDirectory() as tmp:
        kernels = {"working tree": run_block}
        if args.rev or not args.kernel:
            kernels[args.rev or "HEAD~1"] = kernel_at(args.rev or "HEAD~1", Path(tmp))
        for path in args.kernel:
            if not path.is_file():
                raise SystemExit(f"--kernel: no file {path}")
            kernels[path.name] = load_engine(path.resolve())
        for f in kernels.values():  # compile before timing
            g, a, m = cases["1 stream"]
            f(Ekf2State.initial(1, rate), g[:10], a[:10], m[:10])
        rates = {(k, c): [] for k in kernels for c in cases}
        for _ in range(args.rounds):
            for k, f in kernels.items():
                for c, (g, a, m) in cases.items():
                    t0 = time.perf_counter()
                    f(Ekf2State.initial(g.shape[1], rate), g, a, m)
                    rates[k, c].append(g.shape[0] * g.shape[1] / (time.perf_counter() - t0))
    print(f"| case | {' | '.join(kernels)} |  (M sensor-samples/s, best / median of {args.rounds})")
    print("|---|" + "---|" * len(kernels))
    for c in cases:
        cells = [f"{max(rates[k, c]) / 1e6:.2f} / {np.median(rates[k, c]) / 1e6:.2f}" for k in kernels]
        print(f"| {c} | {' | '.join(cells)} |")
    base = next(iter(kernels))
    for k in list(kernels)[1:]:
        ratios = ", ".join(f"{np.median(rates[base, c]) / np.median(rates[k, c]):.3f}" for c in cases)
        print(f"median ratio {base} / {k}: {ratios}")
    print(f"1-min load average at the end: {os.getloadavg()[0]:.2f}; process CPU {time.process_time():.1f} s")


if __name__ == "__main__":
    main()
