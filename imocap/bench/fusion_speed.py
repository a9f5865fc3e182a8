"""Fusion speed: sensor-samples per second on one core, EKF#2 beside VQF in the same run.

- EKF#2 fast path (numba) on 1 stream and on 60 streams batched in one call, correcting every
  sample (the default) and in throughput mode (``correction_rate_hz`` 50 and 30: the corrections
  once per window of 6 or 10 samples at BROAD's 285.7 Hz, the gyro integrated at every sample);
- VQF 2.1.2's C++ ``VQF`` class (``updateBatch``, defaults) on 1 stream — it handles one stream
  per instance, so its 60-stream rate is its 1-stream rate (60 instances run one after another);
- for scale: the readable reference (numpy, per sample) and a lower bound for a numpy version
  batched over sensors (the prediction and accelerometer update alone, 30 array operations).

The process is pinned to one core. Each figure is the best of ``repeat`` runs (the machine is
shared; report the range as well). Signals: a BROAD trial when the data is present, else a
synthetic rotating sensor; the 60 streams are the same signal with independent noise added.

    imocap bench fusion-speed [--repeat 5] [--seconds 120]
"""

from __future__ import annotations

import os
import time

import numpy as np

from imocap.core import rotations as rot
from imocap.core.fusion.ekf2 import run_block
from imocap.core.fusion.ekf2_reference import Ekf2Reference
from imocap.core.fusion.params import DEFAULT
from imocap.core.fusion.state import Ekf2State


def _signals(seconds: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, str]:
    try:
        from imocap.bench.broad import load_trials

        tr = load_trials(only=["21"])[0]
        n = min(len(tr.gyr), int(seconds * tr.rate_hz))
        return tr.gyr[:n], tr.acc[:n], tr.mag[:n], tr.rate_hz, f"BROAD {tr.name} ({n} samples)"
    except FileNotFoundError:
        rate = 285.714
        n = int(seconds * rate)
        t = np.arange(n) / rate
        w = np.stack([1.2 * np.sin(1.3 * t), 0.9 * np.sin(0.7 * t + 1), 1.5 * np.sin(0.45 * t + 2)], -1)
        q = np.empty((n, 4))
        q[0] = rot.identity()
        for k in range(1, n):
            q[k] = rot.integrate_rate(q[k - 1], w[k], 1 / rate)
        rng = np.random.default_rng(0)
        acc = rot.rotate(rot.conj(q), [0, 0, 9.81]) + rng.normal(0, 0.05, (n, 3))
        mag = rot.rotate(rot.conj(q), [0, 15.5, -41.0]) + rng.normal(0, 0.7, (n, 3))
        return w + rng.normal(0, 2e-3, (n, 3)), acc, mag, rate, f"synthetic ({n} samples)"


def _best(fn, repeat: int) -> list[float]:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return times


def _numpy_batched_lower_bound(S: int, steps: int) -> float:
    """Seconds per step of just the prediction and accelerometer update in numpy over S sensors."""
    rng = np.random.default_rng(0)
    q = rot.normalize(rng.normal(size=(S, 4)))
    P = np.tile(np.eye(3) * 1e-4, (S, 1, 1))
    w = rng.normal(size=(S, 3))
    a = rng.normal(size=(S, 3)) + [0, 0, 9.81]
    t0 = time.perf_counter()
    for _ in range(steps):
        qp = rot.normalize(rot.mul(q, rot.from_rotvec(w * 0.0035)))
        Pp = P + np.eye(3) * 1e-9
        aw = rot.rotate(qp, a)
        z = np.stack([aw[:, 1], -aw[:, 0]], -1) / 9.81
        Sm = Pp[:, :2, :2] + np.eye(2) * 1e-2
        K = Pp[:, :, :2] @ np.linalg.inv(Sm)
        d = (K @ z[:, :, None])[:, :, 0]
        P = Pp - K @ Pp[:, :2, :]
        q = rot.normalize(rot.mul(rot.from_rotvec(d), qp))
    return (time.perf_counter() - t0) / steps


def measure(repeat: int = 5, seconds: float = 120.0, streams: int = 60) -> dict:
    """All figures in sensor-samples per second (best, and the range over ``repeat`` runs)."""
    try:
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
        pinned = True
    except (AttributeError, OSError):
        pinned = False
    gyr, acc, mag, rate, source = _signals(seconds)
    T = len(gyr)
    p = DEFAULT
    T60 = max(T // 10, 1000)
    rng = np.random.default_rng(1)
    G = gyr[:T60, None] + rng.normal(0, 1e-3, (T60, streams, 3))
    A = acc[:T60, None] + rng.normal(0, 0.02, (T60, streams, 3))
    M = mag[:T60, None] + rng.normal(0, 0.3, (T60, streams, 3))
    out = {"source": source, "pinned_one_core": pinned, "streams": streams, "modes": list(MODES)}
    for mode, hz in MODES.items():
        pm = p.replace(correction_rate_hz=hz)

        def one(pm=pm):
            run_block(Ekf2State.initial(1, rate, pm), gyr[:, None], acc[:, None], mag[:, None], None, pm)

        def many(pm=pm):
            run_block(Ekf2State.initial(streams, rate, pm), G, A, M, None, pm)

        many()  # compile (numba cache) before timing
        out[f"{mode}_1"] = [T / t for t in _best(one, repeat)]
        out[f"{mode}_{streams}"] = [T60 * streams / t for t in _best(many, repeat)]
    out["load_avg_1min"] = os.getloadavg()[0]
    try:
        from vqf import VQF

        g, a, m = (np.ascontiguousarray(x, dtype=np.float64) for x in (gyr, acc, mag))

        def vqf_run():
            VQF(1.0 / rate).updateBatch(g, a, m)

        out["vqf_1"] = [T / t for t in _best(vqf_run, repeat)]
    except ImportError:
        out["vqf_1"] = None
    n_ref = 1500
    f = Ekf2Reference(p, rate)
    t0 = time.perf_counter()
    for k in range(n_ref):
        f.step(gyr[k], acc[k], mag[k])
    out["reference_1"] = n_ref / (time.perf_counter() - t0)
    out[f"numpy_batched_{streams}_bound"] = streams / _numpy_batched_lower_bound(streams, 300)
    return out


#: row name → correction_rate_hz (0: every sample, the default)
MODES = {"ekf2": 0.0, "ekf2_50hz": 50.0, "ekf2_30hz": 30.0}
_MODE_LABELS = {
    "ekf2": "EKF#2 fast path (numba), every sample (default)",
    "ekf2_50hz": "EKF#2 throughput mode, corrections at 50 Hz",
    "ekf2_30hz": "EKF#2 throughput mode, corrections at 30 Hz",
}


def to_markdown(r: dict) -> str:
    def rng_(v):
        return f"{max(v) / 1e6:.2f} M/s (range {min(v) / 1e6:.2f}–{max(v) / 1e6:.2f})"

    n = r["streams"]
    lines = [
        f"Signals: {r['source']}; pinned to one core: {r['pinned_one_core']}; "
        f"1-min load average at the end: {r['load_avg_1min']:.2f}.",
        "",
        f"| filter | 1 stream | {n} streams batched |",
        "|---|---|---|",
    ] + [f"| {_MODE_LABELS[m]} | {rng_(r[f'{m}_1'])} | {rng_(r[f'{m}_{n}'])} |" for m in r["modes"]]
    if r.get("vqf_1"):
        lines.append(f"| VQF 2.1.2 C++ (one instance per stream) | {rng_(r['vqf_1'])} | {rng_(r['vqf_1'])} |")
        v = max(r["vqf_1"])
        lines += ["", "Ratio to VQF (best against best; targets: ≥ 1 on 1 stream, ≥ 5 on 60 streams):", ""]
        lines += [
            f"- {_MODE_LABELS[m]}: {max(r[f'{m}_1']) / v:.2f}× on 1 stream, "
            f"{max(r[f'{m}_{n}']) / v:.2f}× on {n} streams"
            for m in r["modes"]
        ]
    lines += [
        "",
        f"For scale: readable reference (numpy, per sample) {r['reference_1'] / 1e3:.1f} k/s on 1 stream; "
        f"numpy batched over {n} sensors, prediction + accelerometer update only (a lower bound on its cost): "
        f"at most {r[f'numpy_batched_{n}_bound'] / 1e6:.2f} M/s.",
    ]
    return "\n".join(lines)


def main(repeat: int = 5, seconds: float = 120.0, streams: int = 60) -> dict:
    r = measure(repeat, seconds, streams)
    print(to_markdown(r))
    return r
