"""Fusion on synthetic scenarios with known truth: heading error over time for EKF#2, EKF#1 and VQF 9D.

Scenarios (imocap.core.sim, six body-worn sensors, ICM-20602 + MMC3416 error models, seed 0):

- ``indoor_walk``: 20 s standing, then a 9 min 40 s walk with slow turning through a
  position-dependent indoor field (10 minutes);
- ``magnet_at_rest``: 2 minutes standing while a ferrous block and magnets are brought close
  (the thesis' experiment 4 schedule);
- ``fast_arms``: 20 s standing, 60 s of fast forward arm raises (1 s period), 10 s standing, indoor field.

Every filter gets the same calibrated signals: the offline calibration is the one a switch-on
calibration would find (the true S and the biases at t = 0); what drifts after that is left to
the filters. Heading error: 2·atan|z/w| of q_est ⊗ q_true⁻¹, degrees, after the first 10 s.

    imocap bench fusion-synthetic [--plot docs/img/fusion_walk_heading.png]
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from imocap.core.calibration.triad import SensorCalibration, TriadCalibration
from imocap.core.fusion.metrics import error_angles
from imocap.core.fusion.run import apply_calibration, run_filter
from imocap.core.motion import session
from imocap.core.recording import Recording

RATE_HZ = 100.0
SCENARIOS = {
    "indoor_walk": ([("rest", 20.0), ("walk", 580.0, {"turn_deg_s": 6.0})], "indoor"),
    "magnet_at_rest": ([("rest", 120.0)], "magnet"),
    "fast_arms": ([("rest", 20.0), ("arm_raise", 60.0, {"period_s": 1.0}), ("rest", 10.0)], "indoor"),
}
FILTERS = ("ekf2", "ekf1", "vqf9d")


def switch_on_calibration(rec: Recording) -> dict[str, SensorCalibration]:
    """The calibration a switch-on procedure would find: true S, and the true biases at t = 0."""
    out = {}
    for s, name in enumerate(rec.sensors):
        tri = {}
        for t in ("acc", "gyr", "mag"):
            tri[t] = TriadCalibration(S=rec.extras[f"truth_S_{t}"][s], b=rec.extras[f"truth_bias_{t}"][0, s])
        out[name] = SensorCalibration(**tri)
    return out


def synthesize(name: str, seed: int = 0) -> Recording:
    from imocap.core.sim import synthesize_recording

    segments, environment = SCENARIOS[name]
    motion = session(segments, rate_hz=60.0, seed=seed)
    return synthesize_recording(motion, None, RATE_HZ, seed=seed, environment=environment, joint_truth=False)


def _vqf(gyr, acc, mag, rate):
    from vqf import VQF

    qs = []
    for s in range(gyr.shape[1]):
        g, a, m = (np.ascontiguousarray(x[:, s]) for x in (gyr, acc, mag))
        m = np.where(np.isfinite(m), m, 0.0)  # VQF treats an all-zero field sample as absent
        qs.append(VQF(1.0 / rate).updateBatch(g, a, m)["quat9D"])
    return np.stack(qs, axis=1)


def heading_errors(rec: Recording, filters=FILTERS) -> dict[str, np.ndarray]:
    """Heading error (deg) [T, S] per filter on the calibrated recording."""
    cal = switch_on_calibration(rec)
    acc, gyr, mag = apply_calibration(rec.acc, rec.gyr, rec.mag, rec.sensors, cal)
    out = {}
    for f in filters:
        if f == "vqf9d":
            q = _vqf(gyr, acc, mag, rec.rate_hz)
        else:
            q = run_filter(acc, gyr, mag, rec.rate_hz, t_ns=rec.t_ns, filter=f).q_world_from_sensor
        out[f] = np.degrees(error_angles(q, rec.q_world_from_sensor)["heading"])
    return out


def evaluate(seed: int = 0) -> dict:
    res = {}
    for name in SCENARIOS:
        rec = synthesize(name, seed)
        errs = heading_errors(rec)
        skip = int(10 * rec.rate_hz)
        t_s = np.arange(rec.n_samples) / rec.rate_hz
        res[name] = {
            "seconds": rec.n_samples / rec.rate_hz,
            "t_s": t_s,
            "errors": errs,
            "rmse": {f: float(np.sqrt(np.mean(e[skip:] ** 2))) for f, e in errs.items()},
            "max": {f: float(np.max(e[skip:])) for f, e in errs.items()},
            "per_minute": {
                f: [
                    float(np.sqrt(np.mean(e[int(m * 60 * rec.rate_hz) : int((m + 1) * 60 * rec.rate_hz)] ** 2)))
                    for m in range(int(rec.n_samples / rec.rate_hz // 60))
                ]
                for f, e in errs.items()
            },
        }
    return res


def to_markdown(res: dict) -> str:
    lines = [
        "Heading error (deg), RMS and maximum over the 6 sensors and all samples after the first 10 s:",
        "",
        "| scenario | " + " | ".join(f"{f} RMSE / max" for f in FILTERS) + " |",
        "|---|" + "---|" * len(FILTERS),
    ]
    for name, r in res.items():
        cells = [f"{r['rmse'][f]:.2f} / {r['max'][f]:.1f}" for f in FILTERS]
        lines.append(f"| {name} ({r['seconds']:.0f} s) | " + " | ".join(cells) + " |")
    walk = res.get("indoor_walk")
    if walk:
        n = len(walk["per_minute"]["ekf2"])
        lines += ["", "Indoor walk, heading RMSE per minute (deg):", ""]
        lines.append("| filter | " + " | ".join(f"min {m + 1}" for m in range(n)) + " |")
        lines.append("|---|" + "---|" * n)
        for f in FILTERS:
            lines.append(f"| {f} | " + " | ".join(f"{v:.2f}" for v in walk["per_minute"][f]) + " |")
    return "\n".join(lines)


def plot(res: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(res), 1, figsize=(9, 2.6 * len(res)), constrained_layout=True)
    for ax, (name, r) in zip(np.atleast_1d(axes), res.items(), strict=True):
        k = int(2.0 * RATE_HZ)  # after the initial convergence
        for f in FILTERS:
            ax.plot(r["t_s"][k:], np.sqrt(np.mean(r["errors"][f][k:] ** 2, axis=1)), lw=0.7, label=f)
        ax.set_title(name)
        ax.set_ylabel("heading error,\nRMS of 6 sensors (°)")
        ax.set_xlabel("t (s)")
        ax.legend(loc="upper left")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def main(plot_path: Path | None = None, seed: int = 0) -> dict:
    res = evaluate(seed)
    print(to_markdown(res))
    if plot_path:
        print(f"\nplot: {plot(res, plot_path)}")
    return res
