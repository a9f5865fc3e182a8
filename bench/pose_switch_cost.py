"""CPU time of the step that warms the other model at a magnetometer-robust mode switch, against a steady step.

    .venv/bin/python bench/pose_switch_cost.py

One subject, the shipped birae-6param and birae-3param-rate, M = 8, window 130/30, hop 5, 1 onnxruntime thread,
the window engine (each call recomputes its window); the subject's head is flagged disturbed from frame 300, the
switch's hysteresis set to 0 so that it switches at that push. Prints the median steady step and the switch step,
both in CPU ms (process_time: survives a loaded machine).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "core" / "pose"))

from pose_helpers import SENSORS, segment_motion  # noqa: E402

from imocap.core.pose.mode import FULL, MAG_FREE, ModeParams  # noqa: E402
from imocap.core.pose.online import OnlineScheduler, WindowParams  # noqa: E402
from imocap.core.pose.switching import ModeSwitchingScheduler  # noqa: E402
from imocap.core.pose.uncertainty import mc_dropout  # noqa: E402
from imocap.runtime.pose_model import PoseModel  # noqa: E402


def main() -> None:
    w = WindowParams(past=130, future=30, hop=5, samples=8)
    models = {FULL: "birae-6param", MAG_FREE: "birae-3param-rate"}
    schedulers = {}
    for mode, name in models.items():
        m = PoseModel.load(ROOT / "models" / name, threads=1)
        est = lambda x, keep, m=m: mc_dropout(m.mc_run, x, w.samples, keep)  # noqa: E731
        schedulers[mode] = OnlineScheduler(est, w, kind=m.card.input_kind, rate_hz=m.card.rate_hz)
    sched = ModeSwitchingScheduler(schedulers, ModeParams(enter_ms=0, leave_s=0))
    T = 600
    q = segment_motion(T, seed=1)
    bits = np.zeros((T, 6), bool)
    bits[300:, SENSORS.index("head")] = True
    steady, switch = [], None
    for a in range(0, T, w.hop):
        sched.push(
            "a/b", np.arange(a, a + w.hop) * 16_666_667, q[a : a + w.hop], SENSORS, mag_disturbed=bits[a : a + w.hop]
        )
        c0 = time.process_time()
        sched.step()
        dc = 1e3 * (time.process_time() - c0)
        if a == 300:
            switch = dc
        elif a >= 200:
            steady.append(dc)
    print(
        f"steady step {np.median(steady):.1f} ms CPU (median), switch step {switch:.1f} ms CPU, "
        f"switches {sched.switches}"
    )


if __name__ == "__main__":
    main()
