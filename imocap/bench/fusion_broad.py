"""Fusion accuracy on BROAD: EKF#2, EKF#1, VQF 9D and Madgwick in the same run.

Metric (BROAD's, issue 4): q_err = q_est ⊗ q_gt⁻¹; total 2·acos|w|, heading 2·atan|z/w|,
inclination 2·acos√(w² + z²); RMSE in degrees over ``movement`` samples with finite ground truth;
every filter runs from sample 0 of the trial. A group's figure is the mean of its trials' RMSEs,
the overall figure the mean over all trials.

    imocap bench fusion-broad [--json out.json]
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from imocap.bench.broad import GROUP_ORDER, load_trials
from imocap.bench.peers import LABELS, PEERS
from imocap.core.fusion.metrics import rmse_deg

METRICS = ("total", "heading", "inclination")


def evaluate(peers: list[str] | None = None, only: list[str] | None = None, directory: Path | None = None) -> dict:
    """Run every peer on every trial. Returns {"trials": [...], "groups": {...}, "overall": {...}}."""
    peers = list(peers or PEERS)
    trials = load_trials(directory, only)
    rows = []
    for tr in trials:
        row = {"name": tr.name, "group": tr.report_group, "rmse": {}, "seconds": {}}
        for peer in peers:
            t0 = time.perf_counter()
            q = PEERS[peer](tr.gyr, tr.acc, tr.mag, tr.rate_hz)
            row["seconds"][peer] = time.perf_counter() - t0
            row["rmse"][peer] = rmse_deg(q, tr.quat_gt, tr.movement)
        rows.append(row)
    groups = {}
    for g in GROUP_ORDER:
        sel = [r for r in rows if r["group"] == g]
        if sel:
            groups[g] = {
                "n": len(sel),
                **{p: {m: float(np.mean([r["rmse"][p][m] for r in sel])) for m in METRICS} for p in peers},
            }
    overall = {
        "n": len(rows),
        **{p: {m: float(np.mean([r["rmse"][p][m] for r in rows])) for m in METRICS} for p in peers},
    }
    return {"peers": peers, "trials": rows, "groups": groups, "overall": overall}


def target_met(result: dict) -> tuple[bool, list[str]]:
    """Issue 4's target: EKF#2 mean total RMSE below VQF 9D's overall and in every disturbed group."""
    notes, ok = [], True
    for name, g in [("overall", result["overall"])] + [
        (k, v) for k, v in result["groups"].items() if k != "undisturbed"
    ]:
        e, v = g["ekf2"]["total"], g["vqf9d"]["total"]
        passed = e < v
        ok &= passed
        notes.append(f"{name}: EKF#2 {e:.2f}° vs VQF 9D {v:.2f}° ({'below' if passed else 'NOT below'})")
    return ok, notes


def to_markdown(result: dict) -> str:
    """Per-trial and per-group tables (total / heading / inclination, degrees) plus ratios to VQF."""
    peers = result["peers"]
    head = "| trial | group | " + " | ".join(LABELS[p] for p in peers) + " |"
    sep = "|---|---|" + "---|" * len(peers)
    lines = ["Per trial, RMSE in degrees, total / heading / inclination:", "", head, sep]
    for r in result["trials"]:
        cells = [" / ".join(f"{r['rmse'][p][m]:.2f}" for m in METRICS) for p in peers]
        lines.append(f"| {r['name']} | {r['group']} | " + " | ".join(cells) + " |")
    lines += ["", "Per group (mean of trials), total / heading / inclination; last column EKF#2 ÷ VQF 9D (total):", ""]
    has_ratio = "ekf2" in peers and "vqf9d" in peers
    lines.append("| group (n) | " + " | ".join(LABELS[p] for p in peers) + (" | EKF#2/VQF |" if has_ratio else " |"))
    lines.append("|---|" + "---|" * (len(peers) + int(has_ratio)))
    for name, g in list(result["groups"].items()) + [("all", result["overall"])]:
        cells = [" / ".join(f"{g[p][m]:.2f}" for m in METRICS) for p in peers]
        ratio = f" | {g['ekf2']['total'] / g['vqf9d']['total']:.2f}" if has_ratio else ""
        lines.append(f"| {name} ({g['n']}) | " + " | ".join(cells) + ratio + " |")
    if has_ratio:
        ok, notes = target_met(result)
        lines += [
            "",
            f"Target (EKF#2 below VQF 9D overall and in every disturbed group): {'met' if ok else 'NOT met'}.",
        ]
        lines += [f"- {n}" for n in notes]
    return "\n".join(lines)


#: EKF#2 with one design choice undone each (docs/fusion.md says why each is the default).
ABLATIONS: dict[str, dict] = {
    "defaults": {},
    "thesis eq. 4.8: averaged rate ½(ω_k + ω_{k−1})": {"rate_average": True},
    "thesis eq. 4.11: unit-vector residual after convergence": {"acc_linear_residual": False},
    "no specific-force prefilter": {"acc_prefilter_tau": 0.0},
    "no magnetometer lag estimate (lag 0)": {"mag_delay_estimate": False},
    "fixed lag 15 ms (measured with BROAD's ground truth)": {"mag_delay_estimate": False, "mag_delay": 0.015},
    "heading-only field update (H = [0, 0, 1])": {"mag_heading_only": True},
    "no online hard-iron estimate": {"mag_calib": False},
    "no online accelerometer bias": {"acc_calib": False},
    "per-sample innovation gating, thesis-like (4.13: thr 0.03, ×50 at 0.1)": {
        "acc_scale": 5e-3,
        "acc_threshold": 0.03,
        "acc_prefilter_tau": 0.0,
    },
    "Q grows 100× faster with the rate (q_scale 1e-4)": {"q_scale": 1e-4},
    "loose quasi-static thresholds (0.03 rad/s, 0.3 m/s², 0.05 rad/s)": {
        "qs_gyr_dev": 0.03,
        "qs_acc_dev": 0.3,
        "qs_rate": 0.05,
    },
    "no quasi-static prior on the net turn": {"qs_angle_sigma": 0.0},
    "no end guard: keep a re-solve made just before motion (bias_end_guard_s 0)": {"bias_end_guard_s": 0.0},
    "no re-seat of an unconfirmed magnetic reference (mag_confirm_s 0)": {"mag_confirm_s": 0.0},
    "thesis' mean-rate test, no allowance for the bias' uncertainty (qs_rate_sigmas 0)": {"qs_rate_sigmas": 0.0},
    "accelerometer bias from the norm only (acc_calib_across 0)": {"acc_calib_across": 0.0},
    "gyro bias during motion (bias_motion_tau 100 s)": {"bias_motion_tau": 100.0},
    "throughput mode, corrections at 50 Hz (windows of 6 samples)": {"correction_rate_hz": 50.0},
    "throughput mode, corrections at 30 Hz (windows of 10 samples)": {"correction_rate_hz": 30.0},
    "throughput mode at 50 Hz without online accelerometer bias": {"correction_rate_hz": 50.0, "acc_calib": False},
}


def ablation(directory: Path | None = None) -> dict:
    """EKF#2 with each of ABLATIONS; returns {name: {"overall": …, "groups": …}} of total RMSE (deg)."""
    from imocap.core.fusion.params import Ekf2Params
    from imocap.core.fusion.run import run_filter

    trials = load_trials(directory)
    out = {}
    for name, changes in ABLATIONS.items():
        p = Ekf2Params(**changes)
        per = []
        for tr in trials:
            q = run_filter(tr.acc, tr.gyr, tr.mag, tr.rate_hz, params=p).q_world_from_sensor
            per.append((tr.report_group, rmse_deg(q, tr.quat_gt, tr.movement)))
        out[name] = {
            "overall": {m: float(np.mean([r[m] for _, r in per])) for m in METRICS},
            "groups": {
                g: float(np.mean([r["total"] for gg, r in per if gg == g]))
                for g in GROUP_ORDER
                if any(gg == g for gg, _ in per)
            },
        }
    return out


def ablation_markdown(res: dict) -> str:
    groups = list(next(iter(res.values()))["groups"])
    lines = [
        "EKF#2 with one choice undone, mean RMSE (deg): total / heading / inclination overall, then total per group:",
        "",
        "| variant | all | " + " | ".join(groups) + " |",
        "|---|---|" + "---|" * len(groups),
    ]
    for name, r in res.items():
        o = r["overall"]
        cells = " | ".join(f"{r['groups'][g]:.2f}" for g in groups)
        lines.append(f"| {name} | {o['total']:.2f} / {o['heading']:.2f} / {o['inclination']:.2f} | {cells} |")
    return "\n".join(lines)


def main(json_path: Path | None = None, only: list[str] | None = None, peers: list[str] | None = None) -> dict:
    result = evaluate(peers=peers, only=only)
    print(to_markdown(result))
    if json_path:
        Path(json_path).write_text(json.dumps(result, indent=1))
    return result
