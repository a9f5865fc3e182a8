"""Offline board calibration (thesis ch. 3, Table 3.2/3.3, Fig. 3.19/3.20): every method on the same experiments.

One experiment = one seed: random true S, b of N sensors (the simulator's datasheet draws), their board
recording (protocols #1–#3), the icosahedron recording (20 positions, for the multi-position baselines) and
an independent test set (10 random rests, fast rotations, a level turn, a free fall), all with datasheet
noise and quantisation. Every method calibrates from the same recordings and is scored on the test set:

- Table 3.2: MAE of the 3-axis and norm outputs against the true signals (gauge frame, evaluation.py), mean
  over experiments ± their std; also on the same test set without noise (the calibration's own error);
- S and b errors against the truth (max over sensors, mean over experiments);
- gyro integration drift (Fig. 3.19): angle between the orientation integrated from the calibrated gyro and
  the true one at the end of the test set (deg, mean over sensors);
- global linear acceleration error (Fig. 3.20): RMS of R_world_from_sensor·a − g, the true orientation, over
  the test set (m/s²);
- Table 3.3: norm MAD across the board's sensors, static and dynamic, raw and calibrated;
- uncertainty: the fraction of true per-axis errors inside ±1σ (sigma_static at rest, sigma_dynamic in
  motion) where a method gives σ;
- time to calibrate (CPU and wall seconds);
- end to end: EKF#2 (core fusion) on a synthetic 60-s walk of six sensors with the same true S, b (the same
  seed and draws), calibrated by the estimate vs the truth vs nothing: heading and inclination RMSE.

    imocap bench calibration [--experiments 10] [--sensors 7]
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from imocap.core import rotations as rot
from imocap.core.calibration.board_sim import DEFAULT_ERRORS, NOISELESS, simulate_board, truth_calibration
from imocap.core.calibration.evaluation import (
    calibrated_outputs,
    norm_mad,
    output_errors,
    parameter_errors,
    true_signals_in_gauge,
)
from imocap.core.calibration.gauge import acc_gauge_rotation
from imocap.core.calibration.gyro_integration import orientation_track
from imocap.core.calibration.methods import MethodOptions
from imocap.core.calibration.result import CalibrationResult
from imocap.core.calibration.segmentation import segment
from imocap.core.calibration.triad import TRIADS, SensorCalibration
from imocap.core.calibration.uncertainty import dynamic_mask, rest_mask
from imocap.core.recording import Recording

Method = Callable[..., CalibrationResult]


def experiment_recordings(seed: int, n_sensors: int) -> dict[str, Recording]:
    """The board, icosahedron and test recordings of one experiment (one truth), and the test set without
    noise, drift or quantisation ('test_clean': its errors are the calibration's alone)."""
    recs = {p: simulate_board(n_sensors, seed, protocol=p) for p in ("board", "icosahedron", "test")}
    recs["test_clean"] = simulate_board(n_sensors, seed, protocol="test", errors=NOISELESS)
    return recs


def gyro_drift_deg(sensors: dict[str, SensorCalibration], test: Recording) -> float:
    """Mean over sensors of the angle (deg) between the gyro-integrated and the true rotation over the test set."""
    gyr = calibrated_outputs(sensors, test)["gyr"]
    q_est = orientation_track(gyr, 1.0 / test.rate_hz)[-1]  # q_start_from_end, gauge frame [N, 4]
    q = test.q_world_from_sensor
    Q = np.array([acc_gauge_rotation(S) for S in test.extras["truth_S_acc"]])
    R_true = np.einsum("nij,njk,nlk->nil", Q, rot.to_matrix(rot.mul(rot.conj(q[0]), q[-1])), Q)
    return float(np.degrees(rot.angle(rot.mul(rot.conj(rot.from_matrix(R_true)), q_est))).mean())


def linear_acc_error(sensors: dict[str, SensorCalibration], test: Recording) -> float:
    """RMS (m/s²) of the global linear acceleration R_world_from_sensor·a − g·up with the true orientation, vs truth."""
    acc = calibrated_outputs(sensors, test)["acc"]
    Q = np.array([acc_gauge_rotation(S) for S in test.extras["truth_S_acc"]])
    a_sensor = np.einsum("nji,tnj->tni", Q, acc)  # back from the gauge frame to the package frame
    a_world = rot.rotate(test.q_world_from_sensor, a_sensor)
    true_world = rot.rotate(test.q_world_from_sensor, test.extras["truth_acc_ideal"])
    return float(np.sqrt(np.mean((a_world - true_world) ** 2)))


def sigma_coverage(result: CalibrationResult, test: Recording) -> dict[str, dict[str, float]] | None:
    """{triad: {"static", "dynamic"}}: fraction of per-axis true errors within ±1σ on the test set (None: no σ)."""
    if not result.uncertainty:
        return None
    seg = segment(test.acc, test.gyr, test.mag, test.rate_hz)
    masks = {"static": rest_mask(seg, test.n_samples), "dynamic": dynamic_mask(seg, test.n_samples)}
    cal, true = calibrated_outputs(result.sensors, test), true_signals_in_gauge(test)
    out = {}
    for t in TRIADS:
        err = np.abs(cal[t] - true[t])
        out[t] = {}
        for phase, mask in masks.items():
            sigma = np.array([result.uncertainty[n][t][f"sigma_{phase}"] for n in test.sensors])  # [N, 3]
            out[t][phase] = float(np.mean(err[mask] <= sigma[None]))
    return out


def score(result: CalibrationResult, recs: dict[str, Recording]) -> dict:
    """Every figure of one method on one experiment."""
    test = recs["test"]
    seg = segment(test.acc, test.gyr, test.mag, test.rate_hz)
    masks = {"static": rest_mask(seg, test.n_samples), "dynamic": dynamic_mask(seg, test.n_samples)}
    cal = calibrated_outputs(result.sensors, test)
    return {
        "output": output_errors(result.sensors, test),
        "output_clean": output_errors(result.sensors, recs["test_clean"]),
        "params": parameter_errors(result.sensors, truth_calibration(recs["board"])),
        "gyro_drift_deg": gyro_drift_deg(result.sensors, test),
        "linear_acc_rms": linear_acc_error(result.sensors, test),
        "norm_mad": {p: norm_mad(cal, m) for p, m in masks.items()},
        "coverage": sigma_coverage(result, test),
    }


def raw_scores(recs: dict[str, Recording]) -> dict:
    """The uncalibrated readings scored as a method (S = I, b = 0)."""
    none = CalibrationResult("none", {n: SensorCalibration() for n in recs["board"].sensors})
    return score(none, recs)


def run_methods(
    methods: dict[str, Method], experiments: int, n_sensors: int, seed0: int = 0, progress=None
) -> dict[str, list[dict]]:
    """{method: [score per experiment]} for every method (and 'none'), seeds seed0 … seed0 + experiments − 1."""
    out: dict[str, list[dict]] = {"none": [], **{m: [] for m in methods}}
    for e in range(experiments):
        recs = experiment_recordings(seed0 + e, n_sensors)
        seg = segment(recs["board"].acc, recs["board"].gyr, recs["board"].mag, recs["board"].rate_hz)
        options = MethodOptions(seed=e, positions=recs["icosahedron"])
        out["none"].append(raw_scores(recs))
        for name, fn in methods.items():
            if progress:
                progress(e, name)
            t0, c0 = time.perf_counter(), time.process_time()
            result = fn(recs["board"], seg, options)
            row = score(result, recs)
            row.update(wall_s=time.perf_counter() - t0, cpu_s=time.process_time() - c0)
            out[name].append(row)
    return out


def end_to_end(method: Method, seed: int = 0, seconds: float = 60.0) -> dict[str, dict[str, float]]:
    """EKF#2 on a synthetic walk of six sensors whose true S, b are those of a 6-sensor board of the same seed.

    Returns {"none" | "true" | "estimated" | "estimated (gauge frame)": {"heading", "inclination"}} RMSE (deg)
    over sensors and samples after 2 s; 'estimated (gauge frame)' scores against the truth turned into the
    estimate's frame (the rotation Q of :mod:`imocap.core.calibration.gauge`, which an anatomical calibration
    absorbs).
    """
    from imocap.core.fusion.metrics import error_angles
    from imocap.core.fusion.run import run_recording
    from imocap.core.sim import synthesize_recording

    walk = synthesize_recording(
        "walk", seconds, 100.0, seed=seed, errors=DEFAULT_ERRORS, environment="homogeneous", joint_truth=False
    )
    board = simulate_board(len(walk.sensors), seed)
    if not np.allclose(board.extras["truth_S_gyr"], walk.extras["truth_S_gyr"]):
        raise RuntimeError("end to end: the board and the walk do not share their true S (different draws)")
    seg = segment(board.acc, board.gyr, board.mag, board.rate_hz)
    est = method(board, seg, MethodOptions(seed=seed)).sensors
    rename = dict(zip(board.sensors, walk.sensors, strict=True))
    cals = {
        "none": None,
        "true": {n: truth_calibration(walk)[n] for n in walk.sensors},
        "estimated": {rename[n]: c for n, c in est.items()},
    }
    mask = np.arange(walk.n_samples) >= 2.0 * walk.rate_hz
    q_true = walk.q_world_from_sensor
    Q = np.array([acc_gauge_rotation(S) for S in walk.extras["truth_S_acc"]])
    q_true_gauge = rot.mul(q_true, rot.from_matrix(np.swapaxes(Q, -1, -2))[None])
    out = {}
    for name, cal in cals.items():
        q = run_recording(walk, calibration=cal).q_world_from_sensor
        refs = {name: q_true} if name != "estimated" else {name: q_true, "estimated (gauge frame)": q_true_gauge}
        for label, ref in refs.items():
            e = error_angles(q, ref)
            out[label] = {
                k: float(np.degrees(np.sqrt(np.nanmean(e[k][mask] ** 2)))) for k in ("heading", "inclination")
            }
    return out


def _mean_std(rows: list[dict], *path) -> tuple[float, float]:
    vals = []
    for r in rows:
        v = r
        for p in path:
            v = v[p]
        vals.append(v)
    return float(np.mean(vals)), float(np.std(vals))


UNIT = {"gyr": "rad/s", "acc": "m/s²", "mag": "µT"}


def to_markdown(res: dict[str, list[dict]], e2e: dict | None, n_sensors: int) -> str:
    """The benchmark's tables (docs/benchmarks.md)."""
    lines = [
        f"Table 3.2 protocol: {len(res['none'])} experiments × {n_sensors} sensors; test-set MAE, mean ± std over "
        "the experiments (std: dispersion of the per-experiment MAE)",
        "",
        "| sensor | method | 3-axis MAE | ± std | norm MAE | ± std | noise-free test: 3-axis / norm MAE "
        "| S err (max) | b err (max) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for t in ("gyr", "acc", "mag"):
        for m, rows in res.items():
            ax, ax_s = _mean_std(rows, "output", t, "mae_axis")
            nm, nm_s = _mean_std(rows, "output", t, "mae_norm")
            cax, _ = _mean_std(rows, "output_clean", t, "mae_axis")
            cnm, _ = _mean_std(rows, "output_clean", t, "mae_norm")
            s_err, _ = _mean_std(rows, "params", t, "S_max")
            b_err, _ = _mean_std(rows, "params", t, "b_max")
            lines.append(
                f"| {t} ({UNIT[t]}) | {m} | {ax:.3g} | {ax_s:.2g} | {nm:.3g} | {nm_s:.2g} | {cax:.2g} / {cnm:.2g} "
                f"| {s_err:.2g} | {b_err:.2g} |"
            )
    lines += [
        "",
        "| method | gyro drift at test end (deg) | global linear acc RMS (m/s²) | CPU s | wall s |",
        "|---|---|---|---|---|",
    ]
    for m, rows in res.items():
        d, _ = _mean_std(rows, "gyro_drift_deg")
        a, _ = _mean_std(rows, "linear_acc_rms")
        cpu = f"{np.mean([r['cpu_s'] for r in rows]):.1f}" if "cpu_s" in rows[0] else "—"
        wall = f"{np.mean([r['wall_s'] for r in rows]):.1f}" if "wall_s" in rows[0] else "—"
        lines.append(f"| {m} | {d:.3f} | {a:.4f} | {cpu} | {wall} |")
    lines += ["", "Table 3.3 metric: norm MAD across the board's sensors on the test set (static / dynamic)", ""]
    lines += ["| method | gyr (rad/s) | acc (m/s²) | mag (µT) |", "|---|---|---|---|"]
    for m, rows in res.items():
        cells = []
        for t in ("gyr", "acc", "mag"):
            s, _ = _mean_std(rows, "norm_mad", "static", t)
            d, _ = _mean_std(rows, "norm_mad", "dynamic", t)
            cells.append(f"{s:.3g} / {d:.3g}")
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    cov = {m: rows for m, rows in res.items() if rows[0]["coverage"] is not None}
    if cov:
        lines += ["", "Uncertainty: fraction of true per-axis errors within ±1σ (static / dynamic; 0.68 expected)", ""]
        lines += ["| method | gyr | acc | mag |", "|---|---|---|---|"]
        for m, rows in cov.items():
            cells = []
            for t in ("gyr", "acc", "mag"):
                s, d = (_mean_std(rows, "coverage", t, phase)[0] for phase in ("static", "dynamic"))
                cells.append(f"{s:.2f} / {d:.2f}")
            lines.append(f"| {m} | " + " | ".join(cells) + " |")
    if e2e:
        lines += [
            "",
            "End to end: EKF#2 on a 60-s synthetic walk, six sensors with the board's true S, b (RMSE, deg)",
            "",
        ]
        lines += ["| calibration | heading | inclination |", "|---|---|---|"]
        for name, r in e2e.items():
            lines.append(f"| {name} | {r['heading']:.3f} | {r['inclination']:.3f} |")
    return "\n".join(lines)
