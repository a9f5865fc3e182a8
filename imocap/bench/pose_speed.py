"""Pose serving speed: subjects one core serves at 60 Hz with σ (M MC-dropout passes), and ms per frame.

The online scheduler of the service (imocap.core.pose.online) runs N subjects in lock-step: after
a warm-up of one full window, every frame tick pushes one frame per subject and calls ``step()``,
which runs the due subjects in one onnxruntime call (N·M rows, one thread). Measured per config:

* CPU per subject-frame (process CPU time over the ticks / (ticks · N)): the cost that decides
  **subjects per core at 60 Hz = 1 / (60 · CPU per subject-frame)**;
* compute latency of a frame: the median wall time of a tick that runs the model (a frame waits
  for it on top of the window's ``future`` frames and, for hop h, up to h − 1 frames).

Configs: hop 1, 5, 10; engines fp32 *stream* (the streaming graph: forward LSTM state carried between calls,
backward over the emitted and look-ahead frames, imocap/train/stream.py), fp32 *window* and int8 *window*
(``quantize_dynamic`` QInt8 weights, made on the fly in a temp folder), which recompute the whole window per
call. Window at hop 1 with the default 130 past + 30 future = 160 frames is the thesis' naive reference: the
160-frame window recomputed every frame.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.sites import SENSOR_NAMES
from imocap.core.pose.online import OnlineScheduler, WindowParams
from imocap.runtime.pose_model import DEFAULT_MODEL_DIR, PoseModel, engine, quantize_int8

RATE_HZ = 60.0


def _motion(T: int, S: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(T)[:, None, None, None] / RATE_HZ
    amp = rng.uniform(0.2, 1.0, (1, S, 6, 3))
    ph = rng.uniform(0, 2 * np.pi, (1, S, 6, 3))
    return rot.from_rotvec(amp * np.sin(2 * np.pi * rng.uniform(0.2, 1.5, (1, S, 6, 3)) * t + ph))  # [T, S, 6, 4]


def measure(
    model: PoseModel,
    params: WindowParams,
    subjects: int,
    ticks: int,
    seed: int = 0,
    stagger: bool = False,
    kind: str = "window",
) -> dict:
    """Run ``subjects`` for ``ticks`` frames after a one-window warm-up; figures of the ticks.

    stagger: subject i runs i mod hop frames ahead, so that about subjects/hop of them are due at each
    tick (as subjects that start at random times are) instead of all of them every hop-th tick;
    kind: the scheduler's engine (imocap.runtime.pose_model.ENGINES)."""
    est = engine(model, params.samples, kind)
    sched = OnlineScheduler(est, params, kind=model.card.input_kind, rate_hz=model.card.rate_hz)
    warm = params.past + params.future + params.hop
    names = [f"bench/s{i:03d}" for i in range(subjects)]

    lead = [(i % params.hop) if stagger else 0 for i in range(subjects)]
    q = _motion(warm + ticks + params.hop, subjects, seed)

    def tick(t: int) -> int:
        for i, k in enumerate(names):
            sched.push(k, [t + lead[i]], q[t + lead[i] : t + lead[i] + 1, i], SENSOR_NAMES)
        return sum(len(f) for f in sched.step().values())

    for i, k in enumerate(names):
        if lead[i]:
            sched.push(k, np.arange(lead[i]), q[: lead[i], i], SENSOR_NAMES)
    for t in range(warm):
        tick(t)
    calls0, rows0, busy, busy_cpu = sched.calls, sched.rows, [], []
    cpu0, emitted = time.process_time(), 0
    for t in range(warm, warm + ticks):
        w0, c0, n0 = time.perf_counter(), time.process_time(), sched.calls
        emitted += tick(t)
        if sched.calls > n0:
            busy.append(time.perf_counter() - w0)
            busy_cpu.append(time.process_time() - c0)
    cpu = time.process_time() - cpu0
    per_frame = cpu / (ticks * subjects)
    return {
        "cpu_ms_per_subject_frame": per_frame * 1e3,
        "subjects_per_core_60hz": 1.0 / (RATE_HZ * per_frame),
        "latency_ms_median": float(np.median(busy)) * 1e3 if busy else float("nan"),
        "latency_cpu_ms_median": float(np.median(busy_cpu)) * 1e3 if busy else float("nan"),
        "latency_ms_max": float(np.max(busy)) * 1e3 if busy else float("nan"),
        "calls": sched.calls - calls0,
        "frames": emitted,
        "rows_per_call": (sched.rows - rows0) * params.samples / max(1, sched.calls - calls0),
        "window": params.window,
        "frames_per_call": params.future + params.hop if sched.streaming else params.window,
    }


def main(
    model_dir: Path | None = None,
    samples: int = 8,
    subjects: int = 8,
    ticks: int = 60,
    hops: tuple[int, ...] = (1, 5, 10),
    int8: bool = True,
    repeat: int = 1,
) -> list[dict]:
    """Print a markdown table of every config (best of ``repeat`` runs) and return the rows."""
    model_dir = Path(model_dir or DEFAULT_MODEL_DIR)
    fp32 = PoseModel.load(model_dir, threads=1, seed=0)
    engines = [("fp32 stream", fp32, "stream")] if fp32.stream_session is not None else []
    engines.append(("fp32 window", fp32, "window"))
    tmp = tempfile.TemporaryDirectory()
    if int8:
        q8 = quantize_int8(fp32.path, Path(tmp.name) / "model-int8.onnx")
        engines.append(("int8 window", PoseModel.load(model_dir, threads=1, seed=0, onnx_file=q8), "window"))
    x = np.random.default_rng(0).normal(0, 0.5, (4, 160, 30)).astype(np.float32)
    ref = fp32.run(x)[0]
    rows = []
    print(
        f"model {fp32.model_id} (H={fp32.hidden}{'' if fp32.card.trained else ', UNTRAINED'}), M={samples}, "
        f"{subjects} subjects in lock-step, {ticks} frames timed per config, 1 onnxruntime thread, "
        f"load average {os.getloadavg()[0]:.2f}"
    )
    for name, m, kind in engines:
        dmu = float(np.abs(m.run(x)[0] - ref).max())
        for h in hops:
            for stagger in (False, True) if h > 1 else (False,):
                p = WindowParams(past=130, future=30, hop=h, samples=samples)
                best = None
                for r in range(repeat):
                    res = measure(m, p, subjects, ticks, seed=r, stagger=stagger, kind=kind)
                    if best is None or res["cpu_ms_per_subject_frame"] < best["cpu_ms_per_subject_frame"]:
                        best = res
                best.update(engine=name, hop=h, stagger=stagger, max_abs_dmu_vs_fp32=dmu)
                rows.append(best)
    print()
    print(
        "| engine | hop | subjects due | input frames per call | rows per call | subjects per core at 60 Hz "
        "| CPU ms per subject-frame | compute per frame: CPU ms, median | wall ms, median / max |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        naive = r["hop"] == 1 and r["engine"].endswith("window")
        tag = " (naive reference: 160-frame window every frame)" if naive else ""
        due = "staggered" if r["stagger"] else "lock-step"
        print(
            f"| {r['engine']} | {r['hop']}{tag} | {due} | {r['frames_per_call']} | {r['rows_per_call']:.0f} | "
            f"**{r['subjects_per_core_60hz']:.1f}** | {r['cpu_ms_per_subject_frame']:.2f} | "
            f"{r['latency_cpu_ms_median']:.1f} | {r['latency_ms_median']:.1f} / {r['latency_ms_max']:.1f} |"
        )
    if int8:
        print(f"\nint8 vs fp32 on [4, 160, 30] random inputs: max |Δμ| = {rows[-1]['max_abs_dmu_vs_fp32']:.2e} rad")
    tmp.cleanup()
    return rows
