"""Table 7.4: pose under strong magnetic perturbation — the 6-parameter model, the 3-parameter + rate model
and the service's automatic mode switch, on the same clips in the same run (issue 16 items 2 and 7).

    imocap bench pose --mode pipeline --magnetic [--limit N] [--mag-model DIR] [--json OUT]

Per clip (the bench's pipeline clips: HDM05 test actors, evaluation only; a 3 s I-pose, 0.5 s blend, then
the clip; six raw MIMU signals at 100 Hz with every sensor error of the simulator; a random heading) two
recordings are synthesized from the same motion, sensor errors and seed, giving three conditions:

* ``indoor``: the ``indoor`` environment of the bench's mode pipeline (Table 7.4's "unperturbed" rows);
* ``perturbed``: a **strong indoor field** — :class:`~imocap.core.sim.magnetic.IndoorField` with
  ``STRONG_FIELD`` (3× the reinforcement steel's moment, 3× the ferrous furniture: the field norm near the
  floor spreads well beyond the thesis' 25–88 µT) — plus **magnets and ferrous blocks brought near the
  sensors** during the clip (:func:`perturbation_events`: one approach every ``EVENT_EVERY_S`` s of clip,
  cycling over the six sensors, alternately a NdFeB stack with 100–500 µT peak at the sensor and a 5-cm
  steel block at 6–10 cm, as thesis §4.6 experiment 4). The I-pose (calibration window) is left
  undisturbed: a disturbance there corrupts the anatomical calibration of every model alike.
* ``yaw`` (thesis-style, orientation level, as Table 7.4's "perturbed" rows): the ``indoor`` recording's fused
  sensor orientations with, at each of the same approach events, a heading error on that sensor rising to
  ±30–90° (``YAW_PEAK_DEG``; the models' training augmentation had ≤ 30°) over the event's first half and
  kept afterwards (the drift fusion keeps continuous), its field flagged rejected during the event — what the
  switch sees when fusion's gate catches an interference that has already turned the heading.

Each condition runs fusion (EKF#2, switch-on calibration) and anatomy once; its segments then go to:

* ``6param``: the full model (``--model``, default models/birae-6param);
* ``3param_rate``: the magnetometer-free model (``--mag-model``, default models/birae-3param-rate);
* ``auto``: per frame the model the service's switch would pick — :func:`imocap.core.pose.mode.mode_step`
  with the service's default hysteresis (500 ms / 3 s, chosen before this bench ran, never tuned on these
  clips) on fusion's field-rejected verdict carried onto the grid as anatomy does
  (:func:`imocap.core.anatomy.mag_flags.mag_disturbed_on_grid`).

Inference is offline (whole sequence, both directions, M = 8) by default; ``auto`` then takes each frame
from the chosen model's offline estimate. With ``--window PAST:FUTURE`` every model runs online (hop 5) and
``auto`` is the service's own :class:`~imocap.core.pose.switching.ModeSwitchingScheduler`. Metrics as
:mod:`imocap.bench.pose` (MPJAE per thesis group, σ coverage, Spearman), on the clip's frames; also the
fraction of frames fusion flagged and ``auto`` ran magnetometer-free, and the yaw error of the segments
(perturbed vs indoor).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from imocap.core.sim.magnetic import (
    FERROUS_BLOCK_RADIUS_M,
    MAGNET_STACK_AM2,
    MU0_4PI,
    ApproachEvent,
    IndoorField,
    MagneticEnvironment,
)

#: The strong indoor field's settings (IndoorField's defaults: moment 12 A·m², ferrous_prob 0.08).
STRONG_FIELD = {"moment_am2": 36.0, "ferrous_prob": 0.25}
#: s of clip per approach event; each lasts EVENT_S.
EVENT_EVERY_S, EVENT_S = 2.0, 1.6
MAGNET_PEAK_UT = (100.0, 500.0)
FERROUS_CLOSEST_M = (0.06, 0.10)
#: deg, the ``yaw`` condition's heading error per event (the training augmentation's interference: ≤ 30°).
YAW_PEAK_DEG = (30.0, 90.0)
CONDITIONS = ("indoor", "perturbed", "yaw")
MODELS = ("6param", "3param_rate", "auto")


@dataclass
class Case:
    """One clip under one condition: per model (mu, sigma, truth) on the clip's frames, and diagnostics."""

    by_model: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]
    flagged: float  # fraction of clip frames with an input sensor's field rejected by fusion
    auto_free: float  # fraction of clip frames ``auto`` took from the magnetometer-free model
    yaw_err_deg: np.ndarray  # [K] RMS heading error of each segment over the clip frames, deg


def perturbation_events(start_s: float, end_s: float, n_sensors: int, seed: int) -> list[ApproachEvent]:
    """Approach events between start_s and end_s (s from the recording's start), see the module docstring."""
    rng = np.random.default_rng([seed & 0xFFFFFFFF, 74])
    n = max(1, int((end_s - start_s) // EVENT_EVERY_S))
    spacing = (end_s - start_s) / n
    sensors = rng.permutation(n_sensors)
    events = []
    for e in range(n):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        common = {
            "sensor": int(sensors[e % n_sensors]),
            "t_center_s": start_s + (e + 0.5) * spacing,
            "duration_s": min(EVENT_S, 0.9 * spacing),
            "direction": tuple(direction),
        }
        if e % 2 == 0:
            moment_dir = rng.normal(size=3)
            moment_dir /= np.linalg.norm(moment_dir)
            geom = np.linalg.norm(3.0 * direction * np.dot(direction, moment_dir) - moment_dir)
            closest = (MU0_4PI * MAGNET_STACK_AM2 * geom / rng.uniform(*MAGNET_PEAK_UT)) ** (1.0 / 3.0)
            events.append(
                ApproachEvent(
                    kind="magnet", closest_m=float(closest), size=MAGNET_STACK_AM2, moment_dir=tuple(moment_dir),
                    **common,
                )
            )  # fmt: skip
        else:
            closest = float(rng.uniform(*FERROUS_CLOSEST_M))
            events.append(
                ApproachEvent(kind="ferrous", closest_m=closest, size=float(FERROUS_BLOCK_RADIUS_M), **common)
            )
    return events


def perturbed_environment(start_s: float, end_s: float, n_sensors: int, seed: int) -> MagneticEnvironment:
    """The ``perturbed`` condition's field: strong indoor steel and furniture plus the approach events."""
    sources = (IndoorField(seed=seed, **STRONG_FIELD), *perturbation_events(start_s, end_s, n_sensors, seed))
    return MagneticEnvironment(name="indoor-strong+magnets", sources=sources)


def _yaw_err_deg(q_est: np.ndarray, q_true: np.ndarray) -> np.ndarray:
    """[K] RMS of the heading (rotation about ENU up) of q_true⁻¹·q_est over T frames [T, K, 4], deg."""
    from imocap.core import rotations as rot

    d = rot.mul(q_est, rot.conj(q_true))  # world-frame error
    yaw = 2.0 * np.arctan2(d[..., 3], d[..., 0])
    yaw = (yaw + np.pi) % (2 * np.pi) - np.pi
    return np.degrees(np.sqrt(np.nanmean(yaw**2, axis=0)))


def run_case(clip, models: dict, samples: int, seed: int, condition: str, window, cache: dict) -> Case:
    """Synthesize (or take from ``cache``), fuse and calibrate one clip under ``condition``; pose from every
    model (module docstring). cache: {} per clip; the indoor recording and its fusion are kept there for "yaw"."""
    from imocap.bench import pose as bp
    from imocap.bench.fusion_synthetic import switch_on_calibration
    from imocap.core.anatomy.mag_flags import mag_disturbed_on_grid
    from imocap.core.anatomy.timeline import resample
    from imocap.core.fusion.run import run_recording
    from imocap.core.pipeline import run_pipeline, truth_on_grid
    from imocap.core.sim.pipeline import synthesize_recording

    motion, first = bp.with_i_pose(clip, seed)
    heading = float(np.random.default_rng(seed).uniform(-180, 180))
    start_s, end_s = first / bp.RATE_HZ, motion.n_frames / bp.RATE_HZ
    key = "perturbed" if condition == "perturbed" else "indoor"
    if key not in cache:
        env = perturbed_environment(start_s, end_s, 6, seed) if key == "perturbed" else "indoor"
        rec = synthesize_recording(motion, None, bp.PIPELINE_RATE_HZ, seed=seed, environment=env, heading_deg=heading)
        cache[key] = (rec, run_recording(rec, filter="ekf2", calibration=switch_on_calibration(rec)))
    rec, fused = cache[key]
    q, flags = fused.q_world_from_sensor, fused.flags
    if condition == "yaw":
        q, flags = yaw_perturbation(rec.t_ns, q, flags, perturbation_events(start_s, end_s, 6, seed), seed)
    full = models["6param"]
    p = replace(bp._params(full, bp.RATE_HZ, window, samples), window_s=bp.CALIBRATION_WINDOW_S)
    res = run_pipeline(
        bp.estimator(full, samples), p, t_ns=rec.t_ns, sensors=list(rec.sensors), q_world_from_sensor=q,
        cov=fused.cov, acc=rec.acc,
    )  # fmt: skip
    b = res.anatomy.block
    y = truth_on_grid(rec.t_ns, rec.extras["truth_joint_rotvec"], b.t_ns)
    keep = (b.t_ns >= int(rec.t_ns[0]) + int(start_s * 1e9)) & np.isfinite(y).all(axis=(1, 2))
    bits = mag_disturbed_on_grid(rec.t_ns, flags, b.t_ns)
    frames = {"6param": res.pose, "3param_rate": _pose(models["3param_rate"], b, samples, window)}
    frames["auto"], free = _auto(models, b, bits, frames, samples, window)
    by_model = {}
    for name, fr in frames.items():
        sa, se = fr.sigmas()
        by_model[name] = (fr.joint_rotvec()[keep], np.sqrt(sa**2 + se**2)[keep], y[keep])
    truth_seg = resample(rec.t_ns, rec.extras["truth_q_world_from_segment"], b.t_ns)
    return Case(
        by_model=by_model,
        flagged=float(_any_input(bits, b.sensors)[keep].mean()),
        auto_free=float(free[keep].mean()),
        yaw_err_deg=_yaw_err_deg(b.q_world_from_segment[keep], truth_seg[keep]),
    )


def yaw_perturbation(t_ns, q_world_from_sensor, flags, events, seed: int):
    """The ``yaw`` condition: per approach event a heading error on its sensor that rises as a raised cosine to
    ±YAW_PEAK_DEG (uniform, random sign) over the event's first half and then stays (the drifted heading fusion
    keeps continuous), with the field flagged rejected during the event. (q [T, S, 4], flags [T, S]) → same."""
    from imocap.core import rotations as rot
    from imocap.core.fusion.flags import Flag

    rng = np.random.default_rng([seed & 0xFFFFFFFF, 75])
    s = (np.asarray(t_ns, dtype=np.int64) - int(t_ns[0])) * 1e-9
    yaw = np.zeros(q_world_from_sensor.shape[:2])
    flags = np.array(flags, copy=True)
    for e in events:
        peak = np.radians(rng.uniform(*YAW_PEAK_DEG)) * rng.choice([-1.0, 1.0])
        a = e.t_center_s - e.duration_s / 2
        x = np.clip((s - a) / (e.duration_s / 2), 0.0, 1.0)
        yaw[:, e.sensor] += peak * 0.5 * (1 - np.cos(np.pi * x))
        flags[(s >= a) & (s < a + e.duration_s), e.sensor] |= int(Flag.MAG_DISTURBED | Flag.HEADING_GYRO_ONLY)
    q_yaw = rot.from_rotvec(yaw[..., None] * np.array([0.0, 0.0, 1.0]))
    return rot.mul(q_yaw, q_world_from_sensor), flags


def _any_input(bits: np.ndarray, sensors) -> np.ndarray:
    from imocap.core.pose.mode import disturbed_frames
    from imocap.core.pose.switching import MODEL_SENSORS

    return disturbed_frames(bits.shape[0], bits, sensors, MODEL_SENSORS)


def _pose(model, block, samples: int, window):
    from imocap.bench import pose as bp
    from imocap.core.pipeline import estimate_pose

    p = bp._params(model, bp.RATE_HZ, window, samples)
    return estimate_pose(
        block.t_ns, block.q_world_from_segment, list(block.sensors), bp.estimator(model, samples), p,
        block.stale, block.sigma,
    )  # fmt: skip


def _auto(models: dict, block, bits: np.ndarray, frames: dict, samples: int, window):
    """(PoseFrames of the automatic switch, bool [G] frames from the magnetometer-free model)."""
    from imocap.bench import pose as bp
    from imocap.core.pose.mode import FULL, MAG_FREE, ModeParams, ModeState, mode_step
    from imocap.core.pose.online import OnlineScheduler, PoseFrames
    from imocap.core.pose.switching import ModeSwitchingScheduler

    if window is None:  # offline: each frame from the chosen model's whole-sequence estimate
        _, free = mode_step(ModeParams(), ModeState(), block.t_ns, _any_input(bits, block.sensors))
        a, f = frames["6param"], frames["3param_rate"]
        pick = {
            k: np.where(free[:, None], getattr(f, k), getattr(a, k))
            for k in ("mu", "sigma_aleatoric", "sigma_epistemic")
        }
        return replace(a, **pick), free
    schedulers = {}
    for mode, name in ((FULL, "6param"), (MAG_FREE, "3param_rate")):
        m = models[name]
        p = bp._params(m, bp.RATE_HZ, window, samples)
        schedulers[mode] = OnlineScheduler(bp.estimator(m, samples), p.window, kind=m.card.input_kind, rate_hz=60.0)
    sched = ModeSwitchingScheduler(schedulers)
    parts, free, step = [], [], 3  # 3 frames a message, as anatomy's 20-ms ticks send
    for a in range(0, len(block.t_ns), step):
        sl = slice(a, a + step)
        sched.push(
            "bench", block.t_ns[sl], block.q_world_from_segment[sl], list(block.sensors), stale=block.stale[sl],
            sigma=block.sigma[sl], mag_disturbed=bits[sl],
        )  # fmt: skip
        for fr in [sched.step().get("bench")]:
            if fr is not None:
                parts.append(fr)
                free += [sched.mode("bench") == MAG_FREE] * len(fr)
    last = sched.flush("bench")
    if last is not None:
        parts.append(last)
        free += [sched.mode("bench") == MAG_FREE] * len(last)
    return PoseFrames.concat(parts), np.array(free, bool)


def run(
    model_dir: Path | None = None,
    mag_model_dir: Path | None = None,
    limit: int | None = None,
    window=None,
    samples: int = 8,
    seed: int = 0,
    progress=None,
) -> dict:
    """The ablation's JSON-able result (module docstring)."""
    from imocap.bench import pose as bp
    from imocap.core.pose import metrics
    from imocap.runtime.pose_model import DEFAULT_MODEL_DIR, PoseModel

    t0, c0 = time.perf_counter(), time.process_time()
    models = {
        "6param": PoseModel.load(model_dir or DEFAULT_MODEL_DIR, threads=1, seed=seed),
        "3param_rate": PoseModel.load(
            mag_model_dir or DEFAULT_MODEL_DIR.parent / "birae-3param-rate", threads=1, seed=seed
        ),
    }
    if models["3param_rate"].card.input_kind != "3param_rate":
        raise bp.BenchError(
            f"--mag-model {mag_model_dir}: reads {models['3param_rate'].card.input_kind}, not 3param_rate"
        )
    clips = bp.load_clips(None, None, limit or bp.DEFAULT_PIPELINE_LIMIT, spread=True)
    say = progress or (lambda i, n, name: None)
    seqs = {(c, m): [] for c in CONDITIONS for m in MODELS}
    diag = {c: {"flagged": [], "auto_free": [], "yaw": [], "frames": []} for c in CONDITIONS}
    skipped = []
    for i, clip in enumerate(clips):
        say(i, len(clips), clip.key)
        try:
            cache: dict = {}
            cases = {c: run_case(clip, models, samples, seed + i, c, window, cache) for c in CONDITIONS}
        except (RuntimeError, ValueError) as e:  # the simulator or a calibration gave up on this clip
            skipped.append({"clip": clip.key, "reason": f"{type(e).__name__}: {e}"})
            continue
        for c, case in cases.items():
            for m in MODELS:
                mu, sig, y = case.by_model[m]
                seqs[(c, m)].append((mu, sig, y, clip.motion.offsets, bp.RATE_HZ))
            n = len(case.by_model["6param"][2])
            for k, v in (("flagged", case.flagged), ("auto_free", case.auto_free), ("yaw", case.yaw_err_deg)):
                diag[c][k].append(v)
            diag[c]["frames"].append(n)
    say(len(clips), len(clips), "done")
    if not seqs[("indoor", "6param")]:
        raise bp.BenchError(f"no clip could be scored: {skipped}")
    table = {}
    for c in CONDITIONS:
        w = np.array(diag[c]["frames"], float)
        table[c] = {
            "models": {m: _scores(metrics.evaluate_sequences(seqs[(c, m)])) for m in MODELS},
            "frames_flagged": float(np.average(diag[c]["flagged"], weights=w)),
            "frames_auto_mag_free": float(np.average(diag[c]["auto_free"], weights=w)),
            "segment_yaw_rms_deg": float(np.sqrt(np.average(np.mean(np.square(diag[c]["yaw"]), axis=1), weights=w))),
        }
    return {
        "bench": "pose --magnetic (Table 7.4)",
        "model_ids": {m: models[m].model_id for m in ("6param", "3param_rate")},
        "data": "mocap catalog test split (HDM05 actors mm, tr), evaluation only",
        "clips": len(seqs[("indoor", "6param")]),
        "clip_names": [c.key for c in clips],
        "skipped": skipped,
        "inference": "offline (bidirectional, whole sequence)"
        if window is None
        else f"online {window[0]}/{window[1]}, hop 5",
        "samples": samples,
        "switch": {"enter_ms": 500.0, "leave_s": 3.0},
        "perturbation": {
            "strong_field": STRONG_FIELD,
            "event_every_s": EVENT_EVERY_S,
            "event_s": EVENT_S,
            "magnet_peak_ut": MAGNET_PEAK_UT,
            "ferrous_closest_m": FERROUS_CLOSEST_M,
            "yaw_peak_deg": YAW_PEAK_DEG,
        },
        "conditions": table,
        "eval_seconds": time.perf_counter() - t0,
        "cpu_seconds": time.process_time() - c0,
    }


def _scores(r: dict) -> dict:
    return {"mpjae_deg": r["mpjae_deg"], "sigma": r["sigma"], "frames": r["frames"]}


def markdown(r: dict) -> str:
    """Table 7.4 as markdown."""
    lines = [
        f"{r['clips']} clips ({r['inference']}, M={r['samples']}); models {r['model_ids']['6param']} and "
        f"{r['model_ids']['3param_rate']}; auto = switch after 500 ms disturbed, back after 3 s clear",
        "",
        "| condition | model | distal | tracking | other | all 15 | within 1σ | Spearman |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c, t in r["conditions"].items():
        for m, s in t["models"].items():
            e, g = s["mpjae_deg"], s["sigma"]
            lines.append(
                f"| {c} | {m} | {e['distal']:.2f} | {e['tracking']:.2f} | {e['other']:.2f} | {e['all15']:.2f} | "
                f"{100 * g['within_1sigma']:.1f} % | {g['spearman']:.2f} |"
            )
    lines.append("")
    for c, t in r["conditions"].items():
        lines.append(
            f"{c}: {100 * t['frames_flagged']:.1f} % of frames with an input sensor's field rejected by fusion, "
            f"{100 * t['frames_auto_mag_free']:.1f} % run magnetometer-free by auto; segment heading error "
            f"{t['segment_yaw_rms_deg']:.1f}° RMS"
        )
    lines.append(f"eval {r['eval_seconds']:.0f} s wall, {r['cpu_seconds']:.0f} s CPU")
    return "\n".join(lines)


def main(json_path: Path | None = None, **kwargs) -> dict:
    """Run with a progress bar, print the table, write JSON."""
    from imocap.bench.pose import run_and_report

    return run_and_report("bench pose --magnetic", run, markdown, json_path, **kwargs)
