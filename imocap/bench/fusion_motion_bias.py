"""Gyro bias during motion (issue 14 item 4): EKF#2 as is against EKF#2 with ``bias_motion_tau`` > 0, on every bench.

VQF estimates the gyro bias during motion too; the thesis changes it only in quasi-static intervals.
The option (gyro_bias.motion_bias_step) feeds the tilt part of each correction back into the bias
with time constant τ. Measured here, each bench in the same run for both settings:

- BROAD (13 shared trials): mean total RMSE per group and overall (``imocap bench fusion-broad``'s metric);
- the synthetic scenarios of ``imocap bench fusion-synthetic``: heading RMSE after 10 s, and on the
  lower-body walk (mean of 5 seeds) the total error after per-sensor alignment and the inclination;
- the 30-minute online-calibration bench (``imocap bench fusion-calibration``): gyro-bias error max / RMS.

The convergence probe is a script with its own candidate option (docs/benchmarks.md gives the command).

    imocap bench fusion-motion-bias [--tau 100]
"""

from __future__ import annotations

import numpy as np

from imocap.core.fusion.params import DEFAULT, Ekf2Params


def broad(variants: dict[str, Ekf2Params]) -> dict[str, dict[str, float]]:
    """{variant: {group: mean total RMSE (deg), "all": …}} on the shared BROAD trials."""
    from imocap.bench.broad import GROUP_ORDER, load_trials
    from imocap.core.fusion.metrics import rmse_deg
    from imocap.core.fusion.run import run_filter

    trials = load_trials(None)
    out = {}
    for name, p in variants.items():
        per = [
            (
                tr.report_group,
                rmse_deg(
                    run_filter(tr.acc, tr.gyr, tr.mag, tr.rate_hz, params=p).q_world_from_sensor,
                    tr.quat_gt,
                    tr.movement,
                )["total"],
            )
            for tr in trials
        ]
        row = {g: float(np.mean([e for gg, e in per if gg == g])) for g in GROUP_ORDER if any(gg == g for gg, _ in per)}
        row["all"] = float(np.mean([e for _, e in per]))
        out[name] = row
    return out


def synthetic(variants: dict[str, Ekf2Params], seed: int = 0) -> dict[str, dict[str, float]]:
    """{variant: {scenario: heading RMSE after 10 s (deg), "lower_body aligned"/"lower_body incl": 5-seed means}}."""
    from imocap.bench import fusion_synthetic as fs

    out: dict[str, dict[str, float]] = {name: {} for name in variants}
    for scenario in ("indoor_walk", "magnet_at_rest", "fast_arms"):
        rec = fs.synthesize(scenario, seed)
        skip = int(10 * rec.rate_hz)
        for name, p in variants.items():
            e = fs.heading_errors(rec, ("ekf2",), p)["ekf2"][skip:]
            out[name][scenario] = float(np.sqrt(np.mean(e**2)))
    changes = {name: _changes(p) for name, p in variants.items()}
    summary = fs.lower_body_summary(seed, fs.SEEDS, changes)
    for name in variants:
        out[name]["lower_body aligned"] = float(summary[name][3])
        out[name]["lower_body incl"] = float(summary[name][1])
    return out


def calibration(variants: dict[str, Ekf2Params], minutes: float = 30.0, seed: int = 0) -> dict[str, dict[str, float]]:
    """{variant: gyro-bias error max and RMS (rad/s) of the 30-minute session, scale-only offline calibration}."""
    from imocap.bench import fusion_calibration as fc

    out = {}
    for name, p in variants.items():
        r = fc.evaluate(minutes, seed, "scale-only", base=p)["with online calibration"]
        out[name] = {"gyro bias err max": r["gyro_bias_err_max"], "gyro bias err rms": r["gyro_bias_err_rms"]}
    return out


def _changes(p: Ekf2Params) -> dict:
    return {k: v for k, v in p.to_dict().items() if v != getattr(DEFAULT, k)}


def to_markdown(tables: dict[str, dict[str, dict[str, float]]]) -> str:
    lines = []
    for bench, res in tables.items():
        cols = list(next(iter(res.values())))
        lines += [f"{bench}:", "", "| EKF#2 | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
        for name, row in res.items():
            fmt = "{:.2e}" if bench.startswith("calibration") else "{:.3f}"
            lines.append(f"| {name} | " + " | ".join(fmt.format(row[c]) for c in cols) + " |")
        lines.append("")
    return "\n".join(lines)


def main(tau_s: float = 100.0, seed: int = 0, minutes: float = 30.0) -> dict:
    variants = {
        "as is (thesis)": DEFAULT,
        f"bias during motion, tau {tau_s:g} s": DEFAULT.replace(bias_motion_tau=tau_s),
    }
    tables = {
        "BROAD, mean total RMSE (deg)": broad(variants),
        "synthetic, heading RMSE (deg); lower-body walk: aligned total / inclination RMSE (deg)": synthetic(
            variants, seed
        ),
        f"calibration bench ({minutes:g} min), gyro-bias error (rad/s)": calibration(variants, minutes, seed),
    }
    print(to_markdown(tables))
    return tables
