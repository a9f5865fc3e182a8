"""``imocap pipeline run``: a raw IMU recording (or sensor orientations) in, a pose file with σ out.

``imocap pipeline run --input rec.npz --output pose.npz [--model DIR] [--calibration-window START:END]
[--method static|functional]`` runs fusion (EKF#2) → anatomy (sensor-to-segment calibration on the
I-pose, drift correction, 60 Hz grid) → pose (BiRAE with MC-dropout σ) with the core code the services
run (imocap.core.pipeline). The input is either a raw recording (docs/formats.md: t_ns, sensors, acc,
gyr, mag, rate_hz) or an orientation-level one (t_ns, sensors, q_world_from_sensor, optional cov and
acc; no gyr): then fusion is skipped. A recording with ``truth_joint_rotvec`` (synthetic: ``imocap
synth``) gets its MPJAE per thesis group printed, over the frames after the calibration window.
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

from imocap.cli.errors import CliError
from imocap.cli.pose import ENGINE_HELP, engines

pipeline_app = typer.Typer(
    help="The whole chain offline: raw IMU recording → fusion → anatomy → pose with σ.", no_args_is_help=True
)


def read_input(path: Path):
    """(Recording or None, orientation dict or None, truth dict) of a pipeline input; CliError for anything else.

    The orientation dict has t_ns, sensors, q_world_from_sensor and optional cov, acc; the truth dict
    t_ns, truth_joint_rotvec and truth_offsets where the file carries them."""
    import zipfile

    import numpy as np

    from imocap.core.recording import Recording, RecordingError

    if not path.is_file():
        raise CliError(f"--input {path} does not exist")
    if not zipfile.is_zipfile(path):
        raise CliError(f"--input {path} is not an npz recording (not a zip archive; 'imocap synth' writes one)")
    try:
        with np.load(path, allow_pickle=False) as z:
            keys = set(z.files)
            wanted = ("t_ns", "sensors", "q_world_from_sensor", "truth_joint_rotvec", "truth_offsets")
            small = {k: z[k] for k in wanted if k in keys}
    except (ValueError, OSError, EOFError) as e:
        raise CliError(f"--input {path} is not a readable npz archive ({type(e).__name__})") from None
    truth = {k: small[k] for k in ("truth_joint_rotvec", "truth_offsets") if k in small}
    if "gyr" in keys:
        try:
            rec = Recording.load(path)
        except RecordingError as e:
            raise CliError(f"--input {path}: {e}") from None
        truth["t_ns"] = rec.t_ns
        return rec, None, truth
    need = ("t_ns", "sensors", "q_world_from_sensor")
    missing = [k for k in need if k not in keys]
    if missing:
        raise CliError(
            f"--input {path} is neither a raw recording (t_ns, sensors, acc, gyr, mag, rate_hz) nor an "
            f"orientation recording (t_ns, sensors, q_world_from_sensor): it lacks {', '.join(missing)} "
            f"(has: {', '.join(sorted(keys))})"
        )
    t = np.asarray(small["t_ns"]).astype(np.int64)
    sensors = [str(s) for s in np.atleast_1d(small["sensors"])]
    q = np.asarray(small["q_world_from_sensor"], dtype=float)
    if t.ndim != 1 or q.shape != (len(t), len(sensors), 4):
        raise CliError(
            f"--input {path}: q_world_from_sensor has shape {q.shape}, expected [T, S, 4] = {(len(t), len(sensors), 4)}"
        )
    if len(t) > 1 and np.any(np.diff(t) <= 0):
        raise CliError(f"--input {path}: t_ns must increase strictly")
    with np.load(path, allow_pickle=False) as z:
        ori = {"t_ns": t, "sensors": sensors, "q_world_from_sensor": q}
        for k, shape in (("cov", (len(t), len(sensors), 3, 3)), ("acc", (len(t), len(sensors), 3))):
            if k in z.files:
                a = np.asarray(z[k], dtype=float)
                if a.shape != shape:
                    raise CliError(f"--input {path}: {k} has shape {a.shape}, expected {shape}")
                ori[k] = a
    truth["t_ns"] = t
    return None, ori, truth


@pipeline_app.command("run")
def run(
    input: Path = typer.Option(
        ...,
        "--input",
        "-i",
        help="Raw IMU recording (npz: acc, gyr, mag), or sensor orientations (q_world_from_sensor).",
    ),
    output: Path = typer.Option(..., "--output", "-o", help="Pose file to write (npz, imocap/core/pose/pose_file.py)."),
    model: Path = typer.Option(None, "--model", "-m", help="Pose model folder (default models/birae-6param)."),
    method: str = typer.Option("static", "--method", help="Anatomical calibration: static (I-pose) or functional."),
    calibration_window: str = typer.Option(
        None, "--calibration-window", help="I-pose START:END in s from the first sample (default: first still ≥ 1 s)."
    ),
    windows: Path = typer.Option(
        None, "--windows", help="functional: JSON file mapping i_pose and each movement to (start_s, end_s)."
    ),
    sensor_calibration: Path = typer.Option(
        None, "--sensor-calibration", help="Sensor calibration JSON for fusion (default: identity)."
    ),
    samples: int = typer.Option(8, "--samples", "-M", help="MC-dropout passes (1: deterministic, no epistemic σ)."),
    mode: str = typer.Option("offline", "--mode", help="offline (whole sequence, both ways) or online (as served)."),
    past: int = typer.Option(130, "--past", help="online: window frames at or before each output frame."),
    future: int = typer.Option(30, "--future", help="online: window frames after each output frame."),
    hop: int = typer.Option(5, "--hop", help="online: frames per model call."),
    engine: str = typer.Option("auto", "--engine", help=ENGINE_HELP),
    no_drift: bool = typer.Option(False, "--no-drift", help="Keep the calibrated offsets (no drift correction)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the MC-dropout masks."),
) -> None:
    """Fusion → anatomy → pose on one recording; writes one pose frame per 60 Hz frame with its σ.

    The recording must start with a still I-pose (≥ 1 s; or name it with --calibration-window).
    With truth (a synthetic recording) it prints MPJAE per thesis group after the calibration window.
    """
    import numpy as np
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    from imocap.cli.anatomy import _window
    from imocap.core.anatomy.calibration import CalibrationRejected
    from imocap.core.calibration.triad import CalibrationError
    from imocap.core.pipeline import PipelineParams, run_pipeline, truth_on_grid
    from imocap.core.pose.features import FeatureError
    from imocap.core.pose.online import WindowParams
    from imocap.core.pose.pose_file import save_pose
    from imocap.runtime.pose_model import DEFAULT_MODEL_DIR, ModelError, PoseModel

    if output.suffix != ".npz":
        raise CliError(f"--output {output} must end in .npz")
    if method not in ("static", "functional"):
        raise CliError(f"--method {method!r}: choose static or functional")
    if mode not in ("offline", "online"):
        raise CliError(f"--mode {mode!r}: choose offline or online")
    if samples < 1:
        raise CliError("--samples must be ≥ 1")
    win_s = None
    if windows is not None:
        try:
            win_s = {k: (float(v[0]), float(v[1])) for k, v in json.loads(windows.read_text()).items()}
        except (OSError, ValueError, TypeError, IndexError, AttributeError) as e:
            raise CliError(f"--windows {windows}: must be a JSON object {{name: [start_s, end_s]}} ({e})") from None
    elif method == "functional":
        raise CliError("--method functional needs --windows (a JSON file with i_pose and the movements, in seconds)")
    try:
        wp = WindowParams(past=past, future=future, hop=hop, samples=samples)
    except ValueError as e:
        raise CliError(str(e)) from None
    rec, ori, truth = read_input(input)
    try:
        m = PoseModel.load(model or DEFAULT_MODEL_DIR, threads=1, seed=seed)
    except ModelError as e:
        raise CliError(str(e)) from None
    params = PipelineParams(
        rate_hz=m.card.rate_hz, method=method, window_s=_window(calibration_window), windows_s=win_s,
        drift=not no_drift, mode=mode, window=wp, kind=m.card.input_kind,
    )  # fmt: skip
    est, online = engines(m, samples, engine)
    with Progress(SpinnerColumn(), TextColumn("pipeline: {task.description}"), TimeElapsedColumn()) as bar:
        task = bar.add_task("start", total=None)
        try:
            res = run_pipeline(
                est,
                params,
                recording=rec,
                fusion_calibration=sensor_calibration,
                progress=lambda stage: bar.update(task, description=stage),
                online=online,
                **(ori or {}),
            )
        except CalibrationRejected as e:
            hint = " (give the I-pose with --calibration-window START:END)" if "still" in str(e) else ""
            raise CliError(f"calibration rejected: {e}{hint}") from None
        except FeatureError as e:
            raise CliError(f"--input {input}: {e}") from None
        except (CalibrationError, FileNotFoundError) as e:
            raise CliError(f"--sensor-calibration {sensor_calibration}: {e}") from None
        except ValueError as e:
            raise CliError(str(e)) from None
    fr = res.pose
    extra = {"calibration_end_ns": np.int64(res.calibration_end_ns)}
    y = None
    if "truth_joint_rotvec" in truth:
        y = truth_on_grid(truth["t_ns"], truth["truth_joint_rotvec"], fr.t_ns)
        extra["truth_joint_rotvec"] = y
    save_pose(output, fr, m.model_id, **extra)
    a, b = res.anatomy.window
    t0 = int(res.t_in_ns[0])
    typer.echo(
        f"pipeline: {'raw → fusion → ' if rec is not None else 'orientations → '}anatomy ({method}, I-pose "
        f"{(res.t_in_ns[a] - t0) * 1e-9:.2f}–{(res.t_in_ns[b - 1] - t0) * 1e-9:.2f} s) → pose ({mode}, M={samples}): "
        f"{len(fr)} frames at {params.rate_hz:g} Hz → {output} (model {m.model_id}"
        f"{'' if m.card.trained else ', UNTRAINED'})"
    )
    if y is not None:
        _print_truth_errors(fr, y, res.calibration_end_ns, truth.get("truth_offsets"), params.rate_hz)


def _print_truth_errors(fr, y, after_ns: int, offsets, rate_hz: float) -> None:
    import numpy as np

    from imocap.core.body.skeleton import rest_offsets
    from imocap.core.pose import metrics

    keep = (fr.t_ns > after_ns) & np.isfinite(y).all(axis=(1, 2))
    if not keep.any():
        typer.echo("truth: no frame after the calibration window to score")
        return
    sa, se = fr.sigmas()
    r = metrics.evaluate(
        fr.joint_rotvec()[keep], np.sqrt(sa**2 + se**2)[keep], y[keep],
        rest_offsets() if offsets is None else offsets, rate_hz,
    )  # fmt: skip
    e, s, tp = r["mpjae_deg"], r["sigma"], r["transpose"]
    tg = metrics.THESIS_TARGETS_DEG
    typer.echo(
        f"against truth, {r['frames']} frames after the calibration window — MPJAE (deg): distal {e['distal']:.2f}, "
        f"tracking {e['tracking']:.2f}, other {e['other']:.2f} (thesis synthetic: {tg['distal']}, {tg['tracking']}, "
        f"{tg['other']}); σ: {100 * s['within_1sigma']:.1f} % of |error| ≤ σ, Spearman {s['spearman']:.2f}; "
        f"SIP {tp['sip_err_deg']:.2f}°, global angular {tp['ang_err_deg']:.2f}°, jitter {tp['jitter_m_s3']:.0f} m/s³"
    )


def register(app: typer.Typer) -> None:
    app.add_typer(pipeline_app, name="pipeline")
