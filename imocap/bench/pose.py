"""Pose accuracy, σ calibration and speed on held-out motion capture (thesis §7.6; issue 16 item 7).

    imocap bench pose [--mode segments|pipeline] [--model DIR] [--json OUT] [--limit N]
                      [--data DIR --mapping FILE] [--rate 60|30|15|6] [--window PAST:FUTURE]

Data: by default the test split of the shared mocap catalog — HDM05 actors mm and tr (99 clips, 3.65 min).
This is evaluation: nothing is tuned or selected on it. ``--data DIR`` takes every .amc/.bvh[.xz] file
under DIR instead (``--mapping`` as ``imocap data``'s importer). Clips are loaded at 60 Hz on their own
segment lengths (no retargeting, no mirroring, no time warp), as the dataset builder's test split.

Modes.

* ``segments`` (§7.6.1): ideal segment orientations by forward kinematics plus the dataset builder's
  sensor augmentation (yaw drift, magnetic-interference yaw bumps, white and impulse orientation noise;
  :func:`imocap.core.dataset.build.make_sequence` with the default BuildConfig, the same generator keys
  as the built test split, so this is the distribution of ``imocap data build``'s test.npz).
* ``pipeline``: per clip a 3 s still I-pose, a 0.5 s blend into the clip, then the clip; six raw MIMU
  signals synthesized at 100 Hz with every sensor error of the simulator and the ``indoor`` magnetic
  environment, a random heading; fusion with the switch-on sensor calibration (the true scale and the
  biases at t = 0, as :mod:`imocap.bench.fusion_synthetic`), static anatomical calibration on 1.0–2.9 s,
  drift correction, pose — :func:`imocap.core.pipeline.run_pipeline`, the chain of ``imocap pipeline
  run``. Scored on the clip's frames only. Synthesis is slow (about 1 s of CPU per second of motion), so
  the default ``--limit`` is 16 clips, taken evenly over the sorted test catalog (both actors); the same
  clips are also scored in mode segments (``segments_same_clips``) for the pipeline/segments ratio.
  The hands (no sensor, not scored) are held at identity before synthesis; a clip the simulator's
  rotation spline cannot fit (HDM05's throwBasketball clips turn a shoulder by > 90° between 60 Hz
  frames) is left out and listed under ``skipped`` with the reason.

Inference: offline (whole sequence, both directions; the thesis' end-to-end mode) with M = 8 MC-dropout
passes, or online with ``--window PAST:FUTURE`` (the service's sliding window, hop 5). ``--rate`` keeps
every (60/rate)-th frame (Table 7.3's down-sampling); the model sees the lower rate.

Metrics (imocap.core.pose.metrics): MPJAE per thesis group, σ coverage and Spearman over the 15 predicted
joints' components, TransPose/PIP SIP error, global angular error, position error and jitter (m/s³; the
papers print 10² m/s³), frame-weighted over clips. Baselines in the same run: ``zero_pose`` (identity
for every joint) and ``mean_training_pose`` (the chordal mean rotation of each joint over the training
split ``--train-data``, default data_build/full/train.npz when present). Speed: pose_speed.measure —
the service's online scheduler, 8 subjects, M = 8, hop 5, one core — and the naive reference (hop 1:
the 160-frame window recomputed every frame).
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.joints import MAJOR_JOINTS
from imocap.core.body.motion import Motion
from imocap.core.body.sites import SENSOR_NAMES
from imocap.core.pose import metrics
from imocap.core.pose.online import WindowParams

RATE_HZ = 60.0
DEFAULT_PIPELINE_LIMIT = 16
PIPELINE_RATE_HZ = 100.0
IPOSE_S = 3.0
BLEND_S = 0.5
CALIBRATION_WINDOW_S = (1.0, 2.9)
#: SMPL hands (left_hand, right_hand): set to identity before synthesis in mode pipeline.
HAND_JOINTS = (22, 23)
DEFAULT_TRAIN_DATA = Path(__file__).resolve().parents[2] / "data_build" / "full" / "train.npz"
NOT_DONE = [
    "BiRAE vs the DIP-style baseline on the same split: no DIP-style model is shipped",
    "functional calibration in mode pipeline (the chain supports it: imocap pipeline run --method functional)",
]


class BenchError(ValueError):
    """The bench cannot run as asked; the message says what to change."""


@dataclass
class Clip:
    key: str  # generator key (the dataset builder's, for the test split) and display name
    motion: Motion
    source: str
    licence: str


def mocap_files(data: Path) -> list[Path]:
    """The .amc/.bvh[.xz] files below ``data``, sorted; BenchError when there are none."""
    from imocap.core.sources import MOCAP_SUFFIXES

    if not data.is_dir():
        raise BenchError(f"--data {data} is not a folder")
    files = sorted(p for p in data.rglob("*") if p.is_file() and p.name.lower().endswith(MOCAP_SUFFIXES))
    if not files:
        raise BenchError(f"--data {data}: no .amc/.bvh[.xz] files below it")
    return files


def load_clips(
    data: Path | None = None, mapping: Path | None = None, limit: int | None = None, spread=False, only=None
):
    """The clips to score: the catalog's test split, or every mocap file under ``data``.

    limit: at most this many (the first ones, or evenly spread over the sorted list with ``spread``);
    only: keep just these paths relative to ``data`` (a fine-tuned model's held-out clips)."""
    from imocap.core.mocap import catalog, load_motion

    if data is None:
        try:
            entries = [(c.rel, c.path(), c.dataset, c.licence) for c in catalog(split="test")]
        except FileNotFoundError as e:
            raise BenchError(f"{e}; or give --data DIR with mocap files") from None
    else:
        files = mocap_files(data)
        if only is not None:
            missing = sorted(set(only) - {str(p.relative_to(data)) for p in files})
            if missing:
                raise BenchError(f"--data {data}: no clip {missing[0]} there ({len(missing)} of {len(only)} missing)")
            keep = set(only)
            files = [p for p in files if str(p.relative_to(data)) in keep]
        entries = [(str(p.relative_to(data)), p, "custom", "see the data's own licence") for p in files]
    if limit is not None and limit < len(entries):
        idx = np.linspace(0, len(entries) - 1, limit).round().astype(int) if spread else np.arange(limit)
        entries = [entries[i] for i in idx]
    out = []
    for rel, path, ds, lic in entries:
        try:
            m = load_motion(path, rate_hz=RATE_HZ, mapping=mapping)
        except Exception as e:  # noqa: BLE001 - any importer failure names the file
            raise BenchError(f"cannot read {path}: {e}") from None
        out.append(Clip(rel, m, ds, lic))
    return out


def estimator(model, samples: int, engine: str = "window", masks: str = "fixed"):
    """The scheduler's engine (imocap.runtime.pose_model.ENGINES); offline needs ``window``."""
    from imocap.runtime.pose_model import engine as make_engine

    return make_engine(model, samples, engine, masks)


def _params(model, rate_hz: float, window: tuple[int, int] | None, samples: int):
    from imocap.core.pipeline import PipelineParams

    if window is None:
        return PipelineParams(rate_hz=rate_hz, kind=model.card.input_kind)
    wp = WindowParams(past=window[0], future=window[1], hop=5, samples=samples)
    return PipelineParams(rate_hz=rate_hz, kind=model.card.input_kind, mode="online", window=wp)


def segments_case(clip: Clip, rate_hz: float = RATE_HZ):
    """(t_ns [T], q_world_from_segment [T, 6, 4], truth [T, 24, 3]) of a clip in mode segments at rate_hz."""
    from imocap.core.dataset.build import BuildConfig, make_sequence

    seq = make_sequence(clip.motion, BuildConfig(), f"{clip.key}/0", clip.source, clip.licence)
    k = int(round(RATE_HZ / rate_hz))
    q, y = seq.q_aug[::k], clip.motion.joint_rotvec[::k]
    t_ns = np.arange(len(q), dtype=np.int64) * int(round(1e9 / rate_hz))
    return t_ns, q, y


def with_i_pose(clip: Clip, seed: int) -> tuple[Motion, int]:
    """The clip prefixed by a still I-pose of IPOSE_S s on the clip's body, and the clip's first frame."""
    from imocap.core.motion.session import concatenate
    from imocap.core.motion.standing import i_pose
    from imocap.core.motion.subject import random_subject

    m = clip.motion
    rv = m.joint_rotvec.copy()
    rv[:, list(HAND_JOINTS)] = 0.0  # hands: no sensor, not scored; some HDM05 clips flip them by 160° in a frame
    ip = i_pose(random_subject(np.random.default_rng(seed)), IPOSE_S, RATE_HZ, np.random.default_rng(seed))
    root = ip.root_pos.copy()
    root[:, 1] = m.root_pos[0, 1]  # the clip's pelvis height (a different body than the procedural subject's)
    ip = Motion("i_pose", RATE_HZ, ip.joint_rotvec, root, m.offsets, meta={"static": True})
    clip_m = Motion(m.name, RATE_HZ, rv, m.root_pos, m.offsets, m.source, m.licence)
    return concatenate([ip, clip_m], name=f"i_pose+{m.name}", blend_s=BLEND_S), ip.n_frames


def pipeline_case(clip: Clip, model, params, samples: int, seed: int, engine: str = "auto", masks: str = "fixed"):
    """(mu [G, 24, 3], sigma [G, 24, 3], truth [G, 24, 3]) on the clip's frames of the whole chain."""
    from imocap.bench.fusion_synthetic import switch_on_calibration
    from imocap.core.pipeline import run_pipeline, truth_on_grid
    from imocap.core.sim.pipeline import synthesize_recording

    motion, first = with_i_pose(clip, seed)
    heading = float(np.random.default_rng(seed).uniform(-180, 180))
    rec = synthesize_recording(motion, None, PIPELINE_RATE_HZ, seed=seed, environment="indoor", heading_deg=heading)
    from dataclasses import replace

    p = replace(params, window_s=CALIBRATION_WINDOW_S)
    res = run_pipeline(
        estimator(model, samples, "window", masks),
        p,
        recording=rec,
        fusion_calibration=switch_on_calibration(rec),
        online=estimator(model, samples, engine, masks),
    )
    fr = res.pose
    y = truth_on_grid(rec.t_ns, rec.extras["truth_joint_rotvec"], fr.t_ns)
    start_ns = int(rec.t_ns[0]) + int(first / RATE_HZ * 1e9)
    keep = (fr.t_ns >= start_ns) & np.isfinite(y).all(axis=(1, 2))
    sa, se = fr.sigmas()
    return fr.joint_rotvec()[keep], np.sqrt(sa**2 + se**2)[keep], y[keep]


def mean_training_pose(path: Path | None) -> np.ndarray | None:
    """[24, 3] rad: each joint's chordal mean rotation over a built training split (None: no file)."""
    if path is None or not Path(path).is_file():
        return None
    with np.load(path, allow_pickle=False) as z:
        rv = np.asarray(z["joint_rotvec"], dtype=float)
    q = rot.from_rotvec(rv)  # [N, 24, 4]
    q = np.where(q[..., :1] < 0, -q, q)
    mean = rot.normalize(q.mean(axis=0))
    out = rot.as_rotvec(mean)
    out[[j for j in range(24) if j not in MAJOR_JOINTS]] = 0.0
    return out


def speed(model, samples: int, frames: int = 60) -> dict:
    """Serving speed of the service's online scheduler (pose_speed.measure, the service's engine: the streaming
    graph when the model has one), hop 5, and the naive reference: the window recomputed every frame."""
    from imocap.bench.pose_speed import measure
    from imocap.runtime.pose_model import engine_kind

    kind = engine_kind(model)
    p5 = WindowParams(past=130, future=30, hop=5, samples=samples)
    hop5 = measure(model, p5, 8, frames, stagger=True, kind=kind)
    hop1 = measure(model, WindowParams(past=130, future=30, hop=1, samples=samples), 8, max(10, frames // 3))
    return {
        "subjects_per_core": hop5["subjects_per_core_60hz"],
        "ms_per_frame": hop5["latency_ms_median"],
        "cpu_ms_per_subject_frame": hop5["cpu_ms_per_subject_frame"],
        "config": f"online 130/30, {kind} engine, hop 5, 8 subjects staggered, M={samples}, 1 onnxruntime thread, fp32",
        "naive_hop1": {
            "subjects_per_core": hop1["subjects_per_core_60hz"],
            "ms_per_frame": hop1["latency_ms_median"],
            "config": "160-frame window recomputed every frame, 8 subjects, lock-step",
        },
        "load_average": os.getloadavg()[0],
    }


def run(
    model_dir: Path | None = None,
    mode: str = "segments",
    data: Path | None = None,
    mapping: Path | None = None,
    limit: int | None = None,
    rate_hz: float = RATE_HZ,
    window: tuple[int, int] | None = None,
    samples: int = 8,
    seed: int = 0,
    train_data: Path | None = DEFAULT_TRAIN_DATA,
    with_speed: bool = True,
    speed_frames: int = 60,
    progress=None,
    only: list[str] | None = None,
    engine: str = "auto",
    masks: str = "fixed",
) -> dict:
    """Run the bench; returns the JSON-able result (module doc). only: score just these clips of ``data``."""
    from imocap.runtime.pose_model import DEFAULT_MODEL_DIR, PoseModel, engine_kind

    if mode not in ("segments", "pipeline"):
        raise BenchError(f"--mode {mode!r}: choose segments or pipeline")
    k = RATE_HZ / rate_hz
    if rate_hz <= 0 or abs(k - round(k)) > 1e-9:
        raise BenchError(f"--rate {rate_hz:g}: choose 60 divided by a whole number (60, 30, 20, 15, 12, 10, 6, …)")
    if mode == "pipeline" and rate_hz != RATE_HZ:
        raise BenchError("--rate applies to mode segments (the chain's anatomy grid is 30–120 Hz)")
    if mode == "pipeline" and limit is None:
        limit = DEFAULT_PIPELINE_LIMIT
    if data is not None:
        mocap_files(data)  # fail before loading the model
    model = PoseModel.load(model_dir or DEFAULT_MODEL_DIR, threads=1, seed=seed)
    t0 = time.perf_counter()
    clips = load_clips(data, mapping, limit, spread=mode == "pipeline", only=only)
    say = progress or (lambda i, n, name: None)
    params = _params(model, rate_hz, window, samples)
    est, online = estimator(model, samples, "window", masks), estimator(model, samples, engine, masks)
    from imocap.core.pipeline import estimate_pose

    seqs, seg_same, zero, meanp, skipped = [], [], [], [], []
    mean_pose = mean_training_pose(train_data)
    for i, c in enumerate(clips):
        say(i, len(clips), c.key)
        t, q, y = segments_case(c, rate_hz if mode == "segments" else RATE_HZ)
        fr = estimate_pose(t, q, SENSOR_NAMES, est, params, online=online)
        sa, se = fr.sigmas()
        seg = (fr.joint_rotvec(), np.sqrt(sa**2 + se**2), y, c.motion.offsets, rate_hz)
        if mode == "segments":
            seqs.append(seg)
        else:
            try:
                pp = _params(model, RATE_HZ, window, samples)
                mu, sig, y = pipeline_case(c, model, pp, samples, seed + i, engine, masks)
            except (RuntimeError, ValueError) as e:  # the simulator or a calibration gave up on this clip
                skipped.append({"clip": c.key, "reason": f"{type(e).__name__}: {e}"})
                continue
            seg_same.append(seg)
            seqs.append((mu, sig, y, c.motion.offsets, RATE_HZ))
        y = seqs[-1][2]
        zero.append((np.zeros_like(y), None, y, c.motion.offsets, seqs[-1][4]))
        if mean_pose is not None:
            meanp.append((np.broadcast_to(mean_pose, y.shape), None, y, c.motion.offsets, seqs[-1][4]))
    say(len(clips), len(clips), "done")
    if not seqs:
        raise BenchError(f"no clip could be scored: {skipped}")
    res = metrics.evaluate_sequences(seqs)
    out = {
        "model_id": model.model_id,
        "trained": model.card.trained,
        "mode": mode,
        "data": str(data) if data else "mocap catalog test split (HDM05 actors mm, tr)",
        "clips": len(seqs),
        "frames": res["frames"],
        "rate_hz": rate_hz,
        "inference": (
            "offline (bidirectional, whole sequence)"
            if window is None
            else f"online {window[0]}/{window[1]} (past/future frames), hop 5, {engine_kind(model, engine)} engine"
        )
        + f", {masks} MC masks",
        "samples": samples,
        "mpjae_deg": res["mpjae_deg"],
        "mpjae_deg_per_joint": res["mpjae_deg_per_joint"],
        "sigma": res["sigma"],
        "transpose": res["transpose"],
        "transpose_notes": "root set to identity; ignored joints (identity in prediction and truth): "
        f"{list(metrics.IGNORED_JOINTS)}; SIP joints {list(metrics.SIP_JOINTS)}; jitter in m/s³ "
        "(TransPose/PIP print it /100)",
        "baselines": {"zero_pose": _baseline(zero)},
        "targets": {"mpjae_deg": metrics.THESIS_TARGETS_DEG, "within_1sigma": [0.63, 0.73], "spearman_min": 0.5},
        "not_done": NOT_DONE,
        "eval_seconds": None,
    }
    if meanp:
        out["baselines"]["mean_training_pose"] = _baseline(meanp) | {"train_data": str(train_data)}
    if seg_same:
        same = metrics.evaluate_sequences(seg_same)
        out["segments_same_clips"] = {"mpjae_deg": same["mpjae_deg"], "sigma": same["sigma"]}
        out["pipeline_over_segments"] = {
            g: out["mpjae_deg"][g] / same["mpjae_deg"][g] for g in ("distal", "tracking", "other", "all15")
        }
        out["clip_names"] = [c.key for c in clips]
        out["skipped"] = skipped
    out["eval_seconds"] = time.perf_counter() - t0
    if with_speed:
        out["speed"] = speed(model, samples, speed_frames)
    return out


def _baseline(seqs) -> dict:
    r = metrics.evaluate_sequences(seqs)
    return {"mpjae_deg": r["mpjae_deg"], "transpose": {k: r["transpose"][k] for k in ("sip_err_deg", "ang_err_deg")}}


def markdown(r: dict) -> str:
    """A markdown summary of a result of :func:`run`."""
    e, s, tp = r["mpjae_deg"], r["sigma"], r["transpose"]
    tg = metrics.THESIS_TARGETS_DEG
    lines = [
        f"model `{r['model_id']}`{'' if r['trained'] else ' (UNTRAINED placeholder)'}, mode {r['mode']}, "
        f"{r['clips']} clips, {r['frames']} frames at {r['rate_hz']:g} Hz, {r['inference']}, M={r['samples']}",
        "",
        "| | distal | tracking | other | all 15 | SIP err (deg) | global ang. err (deg) | within 1σ | Spearman |",
        "|---|---|---|---|---|---|---|---|---|",
        f"| **{r['model_id']}** | {e['distal']:.2f} | {e['tracking']:.2f} | {e['other']:.2f} | {e['all15']:.2f} | "
        f"{tp['sip_err_deg']:.2f} | {tp['ang_err_deg']:.2f} | {100 * s['within_1sigma']:.1f} % | {s['spearman']:.2f} |",
    ]
    for name, b in r["baselines"].items():
        be, bt = b["mpjae_deg"], b["transpose"]
        lines.append(
            f"| {name.replace('_', ' ')} | {be['distal']:.2f} | {be['tracking']:.2f} | {be['other']:.2f} | "
            f"{be['all15']:.2f} | {bt['sip_err_deg']:.2f} | {bt['ang_err_deg']:.2f} | — | — |"
        )
    if "segments_same_clips" in r:
        se = r["segments_same_clips"]["mpjae_deg"]
        ss = r["segments_same_clips"]["sigma"]
        lines.append(
            f"| same clips, mode segments | {se['distal']:.2f} | {se['tracking']:.2f} | {se['other']:.2f} | "
            f"{se['all15']:.2f} | | | {100 * ss['within_1sigma']:.1f} % | {ss['spearman']:.2f} |"
        )
    lines.append(
        f"| thesis Table 7.1 target (synthetic) | {tg['distal']} | {tg['tracking']} | {tg['other']} | | | | "
        "68 % ± 5 % | > 0.5 |"
    )
    lines.append("")
    lines.append(
        f"position error {tp['pos_err_cm']:.1f} cm; jitter {tp['jitter_m_s3']:.0f} m/s³ "
        f"(truth's own {tp['jitter_truth_m_s3']:.0f} m/s³); mean σ {s['mean_sigma_deg']:.1f}°, "
        f"within 2σ {100 * s['within_2sigma']:.1f} %"
    )
    if "pipeline_over_segments" in r:
        ratio = r["pipeline_over_segments"]
        lines.append(
            "pipeline / segments MPJAE on the same clips: "
            + ", ".join(f"{g} {v:.2f}×" for g, v in ratio.items())
            + " (target ≤ 1.5×)"
        )
    if "speed" in r:
        sp = r["speed"]
        lines.append(
            f"speed ({sp['config']}): {sp['subjects_per_core']:.1f} subjects per core at 60 Hz, "
            f"{sp['ms_per_frame']:.1f} ms compute per frame; naive reference (hop 1): "
            f"{sp['naive_hop1']['subjects_per_core']:.1f} subjects per core, {sp['naive_hop1']['ms_per_frame']:.1f} ms"
            f" (load average {sp['load_average']:.2f})"
        )
    return "\n".join(lines)


def main(json_path: Path | None = None, **kwargs) -> dict:
    """Run with a rich progress bar, print the markdown summary, write JSON."""
    return run_and_report("bench pose", run, markdown, json_path, **kwargs)


def run_and_report(label: str, run_fn, markdown_fn, json_path: Path | None = None, **kwargs) -> dict:
    """``run_fn(progress=…, **kwargs)`` under a rich progress bar; prints ``markdown_fn`` of the result, writes JSON."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(
        TextColumn(label), BarColumn(), MofNCompleteColumn(), TextColumn("{task.description}"), TimeElapsedColumn(),
    ) as bar:  # fmt: skip
        task = bar.add_task("loading", total=None)
        r = run_fn(progress=lambda i, n, name: bar.update(task, completed=i, total=n, description=name), **kwargs)
    print(markdown_fn(r))
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(r, indent=2))
        print(f"wrote {json_path}")
    return r
