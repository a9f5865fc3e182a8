"""Fusion on synthetic scenarios with known truth: heading error over time for EKF#2, EKF#1 and VQF 9D.

Scenarios (imocap.core.sim, six body-worn sensors, ICM-20602 + MMC3416 error models, seed 0):

- ``indoor_walk``: 20 s standing, then a 9 min 40 s walk with slow turning through a
  position-dependent indoor field (10 minutes);
- ``magnet_at_rest``: 2 minutes standing while a ferrous block and magnets are brought close
  (the thesis' experiment 4 schedule);
- ``fast_arms``: 20 s standing, 60 s of fast forward arm raises (1 s period), 10 s standing, indoor field.
- ``lower_body_walk`` (issue 14, 5b: what a real body-worn recording showed and BROAD does not): nine
  sensors on pelvis, thighs, shanks, ankles and feet (``LOWER_BODY_SITES``), 100 Hz MPU-9150 parts,
  11 s standing then a 9.5 s walk turning at 20 °/s, in the ``floor`` field (building field plus
  the reinforcement mesh under the floor, so the field near the feet is far from the pelvis'), and
  a switch-on gyro bias of up to 0.05 rad/s per sensor that the calibration does not know.

Every filter gets the same calibrated signals: the offline calibration is the one a switch-on
calibration would find (the true S and the biases at t = 0); what drifts after that is left to
the filters. In ``lower_body_walk`` the calibration is the factory's: it misses the switch-on part
of the gyro bias (``truth_gyr_switch_on_bias``). Heading error: 2·atan|z/w| of q_est ⊗ q_true⁻¹,
degrees, after the first 10 s. The lower-body walk is scored as the real recording was, on the
total, inclination and heading error against the truth, and on the total error after a constant
per-sensor alignment (the mean rotation between estimate and truth, fitted alike for every filter;
it removes a constant heading offset such as the local field's direction at switch-on), over the
samples after the first 2 s, with the inclination at the end of the standing (t = 11 s).

    imocap bench fusion-synthetic [--plot docs/img/fusion_walk_heading.png] [--scenario NAME ...]
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from imocap.core import rotations as rot
from imocap.core.calibration.triad import SensorCalibration, TriadCalibration
from imocap.core.fusion.madgwick import madgwick
from imocap.core.fusion.metrics import error_angles
from imocap.core.fusion.run import apply_calibration, run_filter
from imocap.core.motion import session
from imocap.core.recording import Recording

RATE_HZ = 100.0
#: name → (motion segments, magnetic environment); the last one also gets REAL_SENSOR's conditions
SCENARIOS = {
    "indoor_walk": ([("rest", 20.0), ("walk", 580.0, {"turn_deg_s": 6.0})], "indoor"),
    "magnet_at_rest": ([("rest", 120.0)], "magnet"),
    "fast_arms": ([("rest", 20.0), ("arm_raise", 60.0, {"period_s": 1.0}), ("rest", 10.0)], "indoor"),
    "lower_body_walk": ([("rest", 11.0, {"knee_give": 0.0}), ("walk", 9.5, {"turn_deg_s": 20.0})], "floor"),
}
#: scenarios with the real body-worn sensors' conditions: nine lower-body sites, 100 Hz parts,
#: switch-on gyro bias up to 0.05 rad/s the calibration does not know
REAL_SENSOR = ("lower_body_walk",)
REAL_SENSOR_PART = "mpu9150"
SWITCH_ON_GYR_MAX = 0.05  # rad/s
STANDING_S = 11.0  # s, end of the lower-body walk's standing (inclination reported there)
FILTERS = ("ekf2", "ekf1", "vqf9d", "madgwick")


def switch_on_calibration(rec: Recording) -> dict[str, SensorCalibration]:
    """The calibration a switch-on procedure would find: true S, and the true biases at t = 0."""
    out = {}
    for s, name in enumerate(rec.sensors):
        tri = {}
        for t in ("acc", "gyr", "mag"):
            tri[t] = TriadCalibration(S=rec.extras[f"truth_S_{t}"][s], b=rec.extras[f"truth_bias_{t}"][0, s])
        out[name] = SensorCalibration(**tri)
    return out


def factory_calibration(rec: Recording) -> dict[str, SensorCalibration]:
    """The calibration a factory would have found: :func:`switch_on_calibration` without this
    switch-on's gyro bias (``truth_gyr_switch_on_bias``, left for the filters to learn)."""
    cal = switch_on_calibration(rec)
    switch_on = rec.extras.get("truth_gyr_switch_on_bias")
    if switch_on is None:
        return cal
    for s, name in enumerate(rec.sensors):
        g = cal[name].gyr
        cal[name] = SensorCalibration(
            acc=cal[name].acc, gyr=TriadCalibration(S=g.S, b=g.b - switch_on[s]), mag=cal[name].mag
        )
    return cal


def synthesize(name: str, seed: int = 0) -> Recording:
    from imocap.core.body.sites import LOWER_BODY_SITES
    from imocap.core.sim import ErrorConfig, synthesize_recording

    segments, environment = SCENARIOS[name]
    motion = session(segments, rate_hz=60.0, seed=seed)
    kw = {}
    if name in REAL_SENSOR:
        kw = dict(
            part=REAL_SENSOR_PART,
            sites=LOWER_BODY_SITES,
            errors=ErrorConfig(gyr_switch_on_max=SWITCH_ON_GYR_MAX),
        )
    return synthesize_recording(motion, None, RATE_HZ, seed=seed, environment=environment, joint_truth=False, **kw)


def _vqf(gyr, acc, mag, rate):
    from vqf import VQF

    qs = []
    for s in range(gyr.shape[1]):
        g, a, m = (np.ascontiguousarray(x[:, s]) for x in (gyr, acc, mag))
        m = np.where(np.isfinite(m), m, 0.0)  # VQF treats an all-zero field sample as absent
        qs.append(VQF(1.0 / rate).updateBatch(g, a, m)["quat9D"])
    return np.stack(qs, axis=1)


def estimates(rec: Recording, filters=FILTERS, params=None) -> dict[str, np.ndarray]:
    """q_world_from_sensor [T, S, 4] per filter on the calibrated recording (params: EKF#2's, None = defaults)."""
    cal = factory_calibration(rec)
    acc, gyr, mag = apply_calibration(rec.acc, rec.gyr, rec.mag, rec.sensors, cal)
    out = {}
    for f in filters:
        if f == "vqf9d":
            out[f] = _vqf(gyr, acc, mag, rec.rate_hz)
        elif f == "madgwick":
            out[f] = np.stack([madgwick(gyr[:, s], acc[:, s], mag[:, s], rec.rate_hz) for s in range(gyr.shape[1])], 1)
        else:
            kw = {"params": params} if (f == "ekf2" and params is not None) else {}
            out[f] = run_filter(acc, gyr, mag, rec.rate_hz, t_ns=rec.t_ns, filter=f, **kw).q_world_from_sensor
    return out


def heading_errors(rec: Recording, filters=FILTERS, params=None) -> dict[str, np.ndarray]:
    """Heading error (deg) [T, S] per filter on the calibrated recording."""
    qs = estimates(rec, filters, params)
    return {f: np.degrees(error_angles(q, rec.q_world_from_sensor)["heading"]) for f, q in qs.items()}


def aligned(q_est: np.ndarray, q_true: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """q_true [T, S, 4] turned by each sensor's constant world-side alignment to q_est.

    The alignment is the mean rotation of q_est ⊗ q_true⁻¹ over the samples in mask [T] (principal
    eigenvector of the summed quaternion outer products), fitted alike for every filter."""
    err = rot.mul(q_est, rot.conj(q_true))[mask]  # [N, S, 4]
    out = np.empty_like(q_true)
    for s in range(q_true.shape[1]):
        M = err[:, s].T @ err[:, s]
        q_align = np.linalg.eigh(M)[1][:, -1]
        out[:, s] = rot.mul(np.broadcast_to(q_align, q_true[:, s].shape), q_true[:, s])
    return out


def real_sensor_scores(rec: Recording, qs: dict[str, np.ndarray]) -> dict:
    """Scores of the lower-body walk per filter: RMSE (deg) over sensors and samples after 2 s of the
    total, inclination and heading error, total after alignment, and per-sensor inclination at t = 11 s."""
    t_s = np.arange(rec.n_samples) / rec.rate_hz
    mask = t_s >= 2.0
    k_stand = int(STANDING_S * rec.rate_hz) - 1
    out = {}
    for f, q in qs.items():
        e = {k: np.degrees(v) for k, v in error_angles(q, rec.q_world_from_sensor).items()}
        e_al = np.degrees(error_angles(q, aligned(q, rec.q_world_from_sensor, mask))["total"])
        row = {k: float(np.sqrt(np.mean(v[mask] ** 2))) for k, v in e.items()}
        row["aligned"] = float(np.sqrt(np.mean(e_al[mask] ** 2)))
        row["aligned_per_sensor"] = np.sqrt(np.mean(e_al[mask] ** 2, axis=0))
        row["incl_at_standing_end"] = e["inclination"][k_stand]
        out[f] = row
    return out


def field_spread(rec: Recording) -> dict[str, np.ndarray]:
    """The field each sensor saw (truth): norm ÷ the Earth's, min and max [S]; largest difference of its
    horizontal direction from the first sensor's (the pelvis) [S] deg; fraction of samples > 90° off."""
    B = rec.extras["truth_field_world"]
    earth = np.linalg.norm(rec.meta["environment"]["earth_vector_ut"])
    n = np.linalg.norm(B, axis=-1) / earth
    d = (np.degrees(np.arctan2(B[..., 0], B[..., 1]) - np.arctan2(B[:, :1, 0], B[:, :1, 1])) + 180.0) % 360.0 - 180.0
    return {"min": n.min(0), "max": n.max(0), "dir_max": np.abs(d).max(0), "reversed": np.mean(np.abs(d) > 90.0, 0)}


def evaluate(seed: int = 0, scenarios=None, params=None) -> dict:
    res = {}
    for name in scenarios or SCENARIOS:
        rec = synthesize(name, seed)
        qs = estimates(rec, params=params)
        errs = {f: np.degrees(error_angles(q, rec.q_world_from_sensor)["heading"]) for f, q in qs.items()}
        skip = int(10 * rec.rate_hz)
        t_s = np.arange(rec.n_samples) / rec.rate_hz
        res[name] = {
            "seconds": rec.n_samples / rec.rate_hz,
            "sensors": rec.sensors,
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
        if name in REAL_SENSOR:
            res[name]["real_sensor"] = real_sensor_scores(rec, qs)
            res[name]["switch_on_bias"] = np.linalg.norm(rec.extras["truth_gyr_switch_on_bias"], axis=-1)
            res[name]["field"] = field_spread(rec)
    return res


def to_markdown(res: dict) -> str:
    lines = [
        "Heading error (deg), RMS and maximum over the sensors and all samples after the first 10 s:",
        "",
        "| scenario | " + " | ".join(f"{f} RMSE / max" for f in FILTERS) + " |",
        "|---|" + "---|" * len(FILTERS),
    ]
    for name, r in res.items():
        cells = [f"{r['rmse'][f]:.2f} / {r['max'][f]:.1f}" for f in FILTERS]
        lines.append(f"| {name} ({r['seconds']:.0f} s) | " + " | ".join(cells) + " |")
    for name, r in res.items():
        if "real_sensor" in r:
            lines += ["", *real_sensor_markdown(name, r)]
    walk = res.get("indoor_walk")
    if walk:
        n = len(walk["per_minute"]["ekf2"])
        lines += ["", "Indoor walk, heading RMSE per minute (deg):", ""]
        lines.append("| filter | " + " | ".join(f"min {m + 1}" for m in range(n)) + " |")
        lines.append("|---|" + "---|" * n)
        for f in FILTERS:
            lines.append(f"| {f} | " + " | ".join(f"{v:.2f}" for v in walk["per_minute"][f]) + " |")
    return "\n".join(lines)


def real_sensor_markdown(name: str, r: dict) -> list[str]:
    """Table of :func:`real_sensor_scores` (deg) with ratios to VQF 9D, and the aligned total per sensor."""
    sc, fld = r["real_sensor"], r["field"]
    ref = sc["vqf9d"]
    lines = [
        f"{name}: RMSE over the {len(r['sensors'])} sensors after the first 2 s (deg; ratio to VQF 9D), "
        "inclination at the end of the standing (deg, mean / max over sensors):",
        "",
        "| filter | total | inclination | heading | total, aligned per sensor | incl. at 11 s mean / max |",
        "|---|---|---|---|---|---|",
    ]
    for f in FILTERS:
        x = sc[f]
        cells = [f"{x[k]:.2f} ({x[k] / ref[k]:.2f}×)" for k in ("total", "inclination", "heading", "aligned")]
        inc = x["incl_at_standing_end"]
        lines.append(f"| {f} | " + " | ".join(cells) + f" | {inc.mean():.2f} / {inc.max():.2f} |")
    lines += [
        "",
        "Total error after the per-sensor alignment, per sensor (deg; switch-on gyro bias in rad/s):",
        "",
        "| filter | " + " | ".join(r["sensors"]) + " |",
        "|---|" + "---|" * len(r["sensors"]),
        "| bias | " + " | ".join(f"{b:.3f}" for b in r["switch_on_bias"]) + " |",
        "| field norm ÷ Earth's | "
        + " | ".join(f"{a:.2f}–{b:.2f}" for a, b in zip(fld["min"], fld["max"], strict=True))
        + " |",
        "| field direction vs pelvis, max (deg) | " + " | ".join(f"{v:.0f}" for v in fld["dir_max"]) + " |",
        "| reversed (> 90°), % of samples | " + " | ".join(f"{100 * v:.1f}" for v in fld["reversed"]) + " |",
    ]
    for f in FILTERS:
        lines.append(f"| {f} | " + " | ".join(f"{v:.1f}" for v in sc[f]["aligned_per_sensor"]) + " |")
    return lines


#: EKF#2 variants scored beside the peers on the lower-body walk (docs/fusion.md, issue 14 5b)
EKF2_VARIANTS = {
    "ekf2, thesis detector (qs_rate_sigmas 0)": {"qs_rate_sigmas": 0.0},
    "ekf2, acc bias along gravity only (acc_calib_across 0)": {"acc_calib_across": 0.0},
    "ekf2, gyro bias during motion (bias_motion_tau 100)": {"bias_motion_tau": 100.0},
}
SEEDS = 5  # subjects (seeds) of the lower-body summary


def lower_body_summary(seed: int = 0, n_seeds: int = SEEDS, variants=None) -> dict:
    """{row: mean over seeds of :func:`real_sensor_scores`' total, inclination, heading, aligned and the
    mean / max inclination at 11 s} for every peer and every EKF#2 variant (EKF2_VARIANTS)."""
    from imocap.core.fusion.params import Ekf2Params

    variants = EKF2_VARIANTS if variants is None else variants
    rows: dict[str, list] = {}
    for k in range(seed, seed + n_seeds):
        rec = synthesize("lower_body_walk", k)
        qs = estimates(rec)
        for name, changes in variants.items():
            qs[name] = estimates(rec, ("ekf2",), Ekf2Params(**changes))["ekf2"]
        for name, x in real_sensor_scores(rec, qs).items():
            inc = x["incl_at_standing_end"]
            vals = [x["total"], x["inclination"], x["heading"], x["aligned"], inc.mean(), inc.max()]
            rows.setdefault(name, []).append(vals)
    return {name: np.mean(v, axis=0) for name, v in rows.items()}


def lower_body_summary_markdown(summary: dict, n_seeds: int = SEEDS) -> str:
    ref = summary["vqf9d"]
    lines = [
        f"lower_body_walk, mean over {n_seeds} seeds (subjects, sensor errors, fields): RMSE (deg) over the 9 "
        "sensors after 2 s, ratio to VQF 9D; inclination at 11 s (end of the standing), mean / max:",
        "",
        "| filter | total | inclination | heading | total, aligned | incl. at 11 s mean / max |",
        "|---|---|---|---|---|---|",
    ]
    for name, v in summary.items():
        cells = [f"{v[i]:.2f} ({v[i] / ref[i]:.2f}×)" for i in range(4)]
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {v[4]:.2f} / {v[5]:.2f} |")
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
        ax.set_ylabel(f"heading error,\nRMS of {len(r['sensors'])} sensors (°)")
        ax.set_xlabel("t (s)")
        ax.legend(loc="upper left")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def main(plot_path: Path | None = None, seed: int = 0, scenarios=None) -> dict:
    res = evaluate(seed, scenarios)
    print(to_markdown(res))
    if "lower_body_walk" in res:
        print("\n" + lower_body_summary_markdown(lower_body_summary(seed)))
    if plot_path:
        print(f"\nplot: {plot(res, plot_path)}")
    return res
