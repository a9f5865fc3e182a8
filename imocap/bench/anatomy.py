"""Anatomy over a long synthetic session: segment error per minute with and without drift correction,
and how well neutral poses are found (thesis ch. 5; issue 15's evaluation).

Scenario (seed 0 unless given): a ``mixed`` procedural session of ``minutes`` (default 30) at 60 Hz
starting with an I-pose (walks, rests, exercises, head turns, functional moves); the six sensors
mounted with random rotations of up to 30° about random axes; ICM-20602 + MMC3416 errors with their
bias drift, the indoor magnetic field; EKF#2 with the switch-on calibration (the same as
``imocap bench fusion-synthetic``). On top of the fusion output each sensor's earth frame gets a
constant heading offset (uniform ±5°) and a slow heading drift (uniform ±0.3°/min: residual gyro-bias
heading drift that the magnetometer does not remove). The static calibration comes from the first
still second (true subject's I-pose; ``--nominal-subject`` for the nominal one).

Error: root-relative segment orientation (what the pose model sees, eq. 7.2c), angle of
(pelvis⁻¹ ⊗ segment)_est against the truth, RMS over the five non-root segments and the minute's
frames. A third row, "floor", runs the fusion output without the injected offsets and drift: the
error the activity and the fusion itself cause, so the growth the drift adds can be read off.
Neutral-pose detection is scored against the motion's own labels: 'rest' and 'i_pose' parts
are rests, 'walk' parts (minus their first and last 1.5 s of standing) are gait.

    imocap bench anatomy [--minutes 30] [--seed 0] [--json out.json]
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from imocap.core import rotations as rot
from imocap.core.anatomy import reference as ref
from imocap.core.anatomy.calibration import calibrate_static
from imocap.core.anatomy.drift import DriftParams
from imocap.core.anatomy.stillness import find_still_window
from imocap.core.anatomy.timeline import resample, segments_from_orientations
from imocap.core.body.sites import DEFAULT_SITES
from imocap.core.motion import generate
from imocap.core.motion.subject import Subject

RATE_HZ = 60.0


def _scenario(minutes: float, seed: int):
    from imocap.bench.fusion_synthetic import switch_on_calibration
    from imocap.core.fusion.run import run_recording
    from imocap.core.sim.pipeline import synthesize_recording

    rng = np.random.default_rng(seed)
    ax = rng.normal(size=(6, 3))
    ax /= np.linalg.norm(ax, axis=1, keepdims=True)
    mounts = rot.from_rotvec(ax * np.deg2rad(rng.uniform(0.0, 30.0, (6, 1))))
    sites = tuple(s.mounted(q_segment_from_sensor=m) for s, m in zip(DEFAULT_SITES, mounts, strict=True))
    motion = generate("mixed", minutes * 60.0 + 1.0, rate_hz=RATE_HZ, seed=seed)
    rec = synthesize_recording(
        motion, minutes * 60.0, RATE_HZ, seed=seed, environment="indoor", sites=sites, joint_truth=False
    )
    fused = run_recording(rec, calibration=switch_on_calibration(rec))
    t_min = (rec.t_ns - rec.t_ns[0]) * 1e-9 / 60.0
    offset = np.deg2rad(rng.uniform(-5.0, 5.0, 6))
    drift = np.deg2rad(rng.uniform(-0.3, 0.3, 6))
    q_seen = rot.mul(ref.heading_rotation(offset[None] + drift[None] * t_min[:, None]), fused.q_world_from_sensor)
    return motion, rec, fused, q_seen, mounts


def _labels(motion, t_grid_s: np.ndarray):
    """(rest [G] bool, gait [G] bool) from the motion's segments, on grid times (s from the start)."""
    rest = np.zeros(t_grid_s.shape, dtype=bool)
    gait = np.zeros(t_grid_s.shape, dtype=bool)
    for s in motion.meta["segments"]:
        a, b = s["start"] / motion.rate_hz, s["stop"] / motion.rate_hz
        if s["name"] in ("rest", "i_pose"):
            rest |= (t_grid_s >= a) & (t_grid_s < b)
        elif s["name"] == "walk":
            gait |= (t_grid_s >= a + 1.5) & (t_grid_s < b - 1.5)
    return rest, gait


def _onsets(mask: np.ndarray) -> np.ndarray:
    return np.flatnonzero(mask & ~np.concatenate([[False], mask[:-1]]))


def run(minutes: float = 30.0, seed: int = 0, nominal_subject: bool = False) -> dict:
    t0 = time.perf_counter()
    motion, rec, fused, q_seen, mounts = _scenario(minutes, seed)
    t_sim = time.perf_counter() - t0
    found = find_still_window(q_seen, rec.t_ns, min_s=1.0, max_rate=0.1)
    if found is None:
        raise RuntimeError("no still I-pose found at the start of the session")
    a, b = found
    subject = None if nominal_subject else Subject(**motion.meta["subject"])
    cal = calibrate_static(q_seen[a:b], rec.sensors, t_ns=rec.t_ns[a:b], acc=rec.acc[a:b], subject=subject)
    out: dict = {"minutes": minutes, "seed": seed, "calibration_window_s": [a / RATE_HZ, b / RATE_HZ]}
    blocks = {}
    # "floor": the fusion output without the injected offsets and drift (same calibration procedure):
    # what the activity and the fusion's own errors cost, for reading the other two rows
    cal_floor = calibrate_static(
        fused.q_world_from_sensor[a:b], rec.sensors, t_ns=rec.t_ns[a:b], acc=rec.acc[a:b], subject=subject
    )
    cases = (
        ("with", DriftParams(), cal, q_seen),
        ("without", DriftParams(enabled=False), cal, q_seen),
        ("floor", DriftParams(), cal_floor, fused.q_world_from_sensor),
    )
    for name, params, c, q_in in cases:
        t1 = time.perf_counter()
        blocks[name] = segments_from_orientations(
            c, rec.t_ns, q_in, fused.cov, RATE_HZ, acc=rec.acc, drift_params=params
        )
        out[f"anatomy_s_{name}"] = time.perf_counter() - t1
    g = blocks["with"].t_ns
    truth = resample(rec.t_ns, rec.extras["truth_q_world_from_segment"], g)
    r = cal.root_index
    minute = ((g - rec.t_ns[0]) * 1e-9 // 60).astype(int)
    n_min = int(np.ceil(minutes))
    rel_t = rot.mul(rot.conj(truth[:, r : r + 1]), truth)
    for name, blk in blocks.items():
        est = blk.q_world_from_segment
        rel = rot.mul(rot.conj(est[:, r : r + 1]), est)
        err = np.rad2deg(rot.angle_between(rel, rel_t))
        err = np.delete(err, r, axis=1)
        ok = np.all(np.isfinite(err), axis=1) & (g > rec.t_ns[b - 1])
        per_min = [float(np.sqrt(np.mean(err[ok & (minute == k)] ** 2))) for k in range(n_min)]
        out[f"rms_per_minute_{name}"] = per_min
        first = ok & (minute < 5)
        last = ok & (minute >= n_min - 5)
        out[f"rms_first5_{name}"] = float(np.sqrt(np.mean(err[first] ** 2)))
        out[f"rms_last5_{name}"] = float(np.sqrt(np.mean(err[last] ** 2)))
        out[f"per_segment_rms_{name}"] = dict(
            zip(
                [s for k, s in enumerate(cal.sensors) if k != r],
                np.sqrt(np.nanmean(err[ok] ** 2, axis=0)).round(2).tolist(),
                strict=True,
            )
        )
    ev = blocks["with"].events
    out["drift_corrections"] = sum(1 for e in ev if e["kind"] == "drift_correction")
    # neutral-pose detection against the labels (re-run the detector on the grid for its mask)
    from imocap.core.anatomy.drift import DriftState, drift_update

    q_grid = resample(rec.t_ns, q_seen, g)
    acc_grid = blocks["with"].acc
    _, _, neutral, _ = drift_update(DriftState.initial(cal), DriftParams(), cal, g, q_grid, acc_grid)
    rest, gait = _labels(motion, (g - rec.t_ns[0]) * 1e-9)
    on = _onsets(neutral)
    rest_parts = _onsets(rest)
    out["neutral"] = {
        "rest_frames_detected_pct": float(100 * neutral[rest].mean()) if rest.any() else float("nan"),
        "gait_frames_detected_pct": float(100 * neutral[gait].mean()) if gait.any() else float("nan"),
        "onsets_in_rest": int(rest[on].sum()),
        "onsets_in_gait": int(gait[on].sum()),
        "onsets_elsewhere": int((~rest[on] & ~gait[on]).sum()),
        "rest_parts": int(rest_parts.size),
        "rest_parts_detected": int(sum(neutral[k : k + int(np.argmin(rest[k:]) or 1)].any() for k in rest_parts)),
    }
    out["simulate_and_fuse_s"] = t_sim
    return out


def markdown(res: dict) -> str:
    lines = [
        f"{res['minutes']:g}-minute session, seed {res['seed']}: root-relative segment error (RMS of the five "
        "non-root segments, deg)",
        "",
        "| minute | " + " | ".join(str(k + 1) for k in range(len(res["rms_per_minute_with"]))) + " |",
        "|---|" + "---|" * len(res["rms_per_minute_with"]),
        "| with drift correction | " + " | ".join(f"{v:.2f}" for v in res["rms_per_minute_with"]) + " |",
        "| without | " + " | ".join(f"{v:.2f}" for v in res["rms_per_minute_without"]) + " |",
        "| floor (no injected offsets/drift) | " + " | ".join(f"{v:.2f}" for v in res["rms_per_minute_floor"]) + " |",
        "",
        "| | first 5 min | last 5 min | last / first |",
        "|---|---|---|---|",
    ]
    for name, label in (("with", "with drift correction"), ("without", "without"), ("floor", "floor")):
        f, la = res[f"rms_first5_{name}"], res[f"rms_last5_{name}"]
        lines.append(f"| {label} | {f:.2f} | {la:.2f} | {la / f:.2f} |")
    n = res["neutral"]
    lines += [
        "",
        f"Drift corrections: {res['drift_corrections']}. Neutral-pose detection: {n['rest_frames_detected_pct']:.0f} % "
        f"of rest frames, {n['gait_frames_detected_pct']:.2f} % of gait frames; onsets in rests "
        f"{n['onsets_in_rest']}, in gait {n['onsets_in_gait']}, elsewhere {n['onsets_elsewhere']}; "
        f"rest parts detected {n['rest_parts_detected']} of {n['rest_parts']}.",
        "",
        f"Per segment (RMS, deg) with: {res['per_segment_rms_with']}; without: {res['per_segment_rms_without']}; "
        f"floor: {res['per_segment_rms_floor']}.",
    ]
    return "\n".join(lines)


def main(minutes: float = 30.0, seed: int = 0, json_path: Path | None = None, nominal_subject: bool = False) -> dict:
    res = run(minutes, seed, nominal_subject)
    print(markdown(res))
    if json_path is not None:
        Path(json_path).write_text(json.dumps(res, indent=1))
    return res
