"""``imocap bench``: benchmarks whose figures go to docs/benchmarks.md (logic in imocap.bench)."""

from __future__ import annotations

from pathlib import Path

import typer

from imocap.cli.errors import CliError

bench_app = typer.Typer(help="Benchmarks (figures and the commands that reproduce them: docs/benchmarks.md).")


@bench_app.command("fusion-broad")
def fusion_broad(
    json_out: Path = typer.Option(None, "--json", help="Also write all per-trial figures to this JSON file."),
    only: list[str] = typer.Option(None, "--only", help="Trials whose name starts with this (repeatable)."),
    ablation: bool = typer.Option(False, "--ablation", help="Instead: EKF#2 with each design choice undone."),
) -> None:
    """Accuracy on BROAD: EKF#2, EKF#1, VQF 9D and Madgwick (β = 0.1), RMSE per trial and group."""
    from imocap.bench import fusion_broad as fb

    try:
        if ablation:
            typer.echo(fb.ablation_markdown(fb.ablation()))
            return
        fb.main(json_path=json_out, only=only or None)
    except FileNotFoundError as e:
        raise CliError(str(e)) from e
    except ImportError as e:
        raise CliError(f"{e}: the peer VQF needs the dev extra (pip install -e '.[dev]')") from e


@bench_app.command("fusion-speed")
def fusion_speed(
    repeat: int = typer.Option(5, "--repeat", help="Runs per figure; the best and the range are reported."),
    seconds: float = typer.Option(120.0, "--seconds", help="Length of the 1-stream signal (s)."),
    streams: int = typer.Option(60, "--streams", help="Streams batched in one call."),
) -> None:
    """Sensor-samples per second on one core: EKF#2 on 1 and N streams, VQF in the same run."""
    from imocap.bench import fusion_speed as fs

    if repeat < 1 or streams < 1 or seconds <= 0:
        raise CliError("--repeat and --streams must be ≥ 1 and --seconds > 0")
    fs.main(repeat=repeat, seconds=seconds, streams=streams)


@bench_app.command("anatomy-speed")
def anatomy_speed(
    subjects: int = typer.Option(50, "--subjects", help="Subjects tracked side by side."),
    seconds: float = typer.Option(20.0, "--seconds", help="Hub time of data per subject (s)."),
    input_hz: float = typer.Option(100.0, "--input-hz", help="Orientation rate from fusion (Hz)."),
    repeat: int = typer.Option(3, "--repeat", help="Runs; the range is reported."),
    tracker: bool = typer.Option(
        False, "--tracker", help="Time the reference (one SegmentTracker per subject) instead of the bank."
    ),
) -> None:
    """Subjects one core's anatomy stage carries at 60 Hz (calibrated tracking, drift correction on)."""
    from imocap.bench import anatomy_speed as a

    if subjects < 1 or seconds <= 0 or input_hz <= 0 or repeat < 1:
        raise CliError("--subjects and --repeat must be ≥ 1, --seconds and --input-hz > 0")
    a.main(subjects=subjects, seconds=seconds, input_hz=input_hz, repeat=repeat, tracker=tracker)


@bench_app.command("fusion-synthetic")
def fusion_synthetic(
    plot: Path = typer.Option(None, "--plot", help="Also draw heading error over time to this PNG."),
    seed: int = typer.Option(0, "--seed", help="Seed of the synthetic recordings."),
    scenario: list[str] = typer.Option(
        None,
        "--scenario",
        help="Run only this scenario (repeatable): indoor_walk, magnet_at_rest, fast_arms, lower_body_walk.",
    ),
) -> None:
    """Heading error over time on synthetic scenarios (indoor walk, magnet at rest, fast arms, lower-body walk
    with the real sensors' conditions): EKF#2, EKF#1, VQF 9D, Madgwick."""
    from imocap.bench import fusion_synthetic as fs

    unknown = sorted(set(scenario or ()) - set(fs.SCENARIOS))
    if unknown:
        raise CliError(f"unknown scenario(s) {', '.join(unknown)}; choose from {', '.join(fs.SCENARIOS)}")
    try:
        fs.main(plot_path=plot, seed=seed, scenarios=scenario or None)
    except ImportError as e:
        raise CliError(f"{e}: the peer VQF needs the dev extra (pip install -e '.[dev]')") from e


@bench_app.command("fusion-motion-bias")
def fusion_motion_bias(
    tau: float = typer.Option(100.0, "--tau", help="Time constant of the gyro bias during motion (s, > 0)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the synthetic recordings."),
) -> None:
    """Gyro bias during motion (option bias_motion_tau) against EKF#2 as is: BROAD per group, the synthetic
    scenarios, the 30-minute calibration bench."""
    from imocap.bench import fusion_motion_bias as fm

    if not tau > 0:
        raise CliError(f"--tau must be positive seconds, got {tau}")
    try:
        fm.main(tau_s=tau, seed=seed)
    except ImportError as e:
        raise CliError(f"{e}: the peer VQF needs the dev extra (pip install -e '.[dev]')") from e


@bench_app.command("fusion-calibration")
def fusion_calibration(
    minutes: float = typer.Option(30.0, "--minutes", help="Length of the synthetic session (min)."),
    offline: str = typer.Option("scale-only", "--offline", help="Offline calibration: scale-only or switch-on."),
    seed: int = typer.Option(0, "--seed", help="Seed of the synthetic session."),
) -> None:
    """Online calibration (thesis Table 4.2): gyro-bias error, accelerometer and magnetometer norm deviation."""
    from imocap.bench import fusion_calibration as fc

    if offline not in ("scale-only", "switch-on"):
        raise CliError(f"--offline {offline!r}: choose scale-only or switch-on")
    if minutes <= 1.0:
        raise CliError("--minutes must be more than 1 (the first minute is not scored)")
    fc.main(minutes=minutes, seed=seed, offline=offline)


@bench_app.command("calibration")
def calibration(
    experiments: int = typer.Option(10, "--experiments", help="Experiments (seeds), each with its own random truth."),
    sensors: int = typer.Option(7, "--sensors", help="Sensors on the board."),
    method: list[str] = typer.Option(
        None, "--method", help="Methods to compare (default: weak, baseline and two-tier where importable)."
    ),
    seed: int = typer.Option(0, "--seed", help="Seed of the first experiment."),
    end_to_end: bool = typer.Option(True, help="Also run EKF#2 on a synthetic walk calibrated by 'weak'."),
) -> None:
    """Offline board calibration (thesis Table 3.2/3.3, Fig. 3.19/3.20): every method on the same experiments."""
    from rich.progress import Progress

    from imocap.bench import calibration as bc
    from imocap.cli.calibrate import METHODS, load_method

    if experiments < 1 or sensors < 2:
        raise CliError("--experiments must be ≥ 1 and --sensors ≥ 2 (the norm dispersion needs two)")
    names = list(method) if method else list(METHODS)
    fns = {}
    for name in names:
        try:
            fns[name] = load_method(name)
        except CliError as e:
            if method:
                raise
            typer.echo(f"skipping {name}: {e}", err=True)
    with Progress() as bar:
        task = bar.add_task("calibrating", total=experiments * len(fns))
        res = bc.run_methods(fns, experiments, sensors, seed, lambda e, m: bar.update(task, advance=1, description=m))
    e2e = bc.end_to_end(fns.get("weak") or load_method("weak"), seed) if end_to_end else None
    typer.echo(bc.to_markdown(res, e2e, sensors))


@bench_app.command("pose-speed")
def pose_speed(
    model: Path = typer.Option(None, "--model", "-m", help="Model folder (default models/birae-6param)."),
    samples: int = typer.Option(8, "--samples", "-M", help="MC-dropout passes per window."),
    subjects: int = typer.Option(8, "--subjects", help="Subjects served in lock-step."),
    frames: int = typer.Option(60, "--frames", help="Frames timed per config (after a one-window warm-up)."),
    hops: str = typer.Option("1,5,10", "--hops", help="Comma-separated hops (1 = the naive per-frame reference)."),
    int8: bool = typer.Option(True, "--int8/--no-int8", help="Also time an int8 copy (quantize_dynamic)."),
    repeat: int = typer.Option(1, "--repeat", help="Runs per config; the best is reported."),
) -> None:
    """Pose serving: subjects per core at 60 Hz with σ (M passes) and ms per frame, fp32 and int8, per hop."""
    from imocap.bench import pose_speed as ps
    from imocap.runtime.pose_model import ModelError

    try:
        hop_t = tuple(int(h) for h in hops.split(",") if h.strip())
    except ValueError:
        raise CliError(f"--hops {hops!r}: give whole numbers separated by commas, e.g. 1,5,10") from None
    if not hop_t or min(hop_t) < 1 or samples < 1 or subjects < 1 or frames < 1 or repeat < 1:
        raise CliError("--hops, --samples, --subjects, --frames and --repeat must be ≥ 1")
    try:
        ps.main(model, samples=samples, subjects=subjects, ticks=frames, hops=hop_t, int8=int8, repeat=repeat)
    except ModelError as e:
        raise CliError(str(e)) from None


@bench_app.command("pose-stream")
def pose_stream(
    data: Path = typer.Option(Path("data_build/full/val.npz"), "--data", help="A built split (imocap data build)."),
    model: Path = typer.Option(None, "--model", "-m", help="Model folder (default models/birae-6param)."),
    samples: int = typer.Option(1, "--samples", "-M", help="MC-dropout passes (1: deterministic)."),
    parts: int = typer.Option(9, "--parts", help="Stretches of the stream the table reports."),
) -> None:
    """Streaming vs window engine over one long stream (a split's sequences back to back), per stretch."""
    from imocap.bench import pose_stream as pst
    from imocap.runtime.pose_model import ModelError

    if samples < 1 or parts < 1:
        raise CliError("--samples and --parts must be ≥ 1")
    try:
        pst.main(data, model, samples=samples, parts=parts)
    except (FileNotFoundError, ModelError) as e:
        raise CliError(str(e)) from None


@bench_app.command("anatomy")
def anatomy(
    minutes: float = typer.Option(30.0, "--minutes", help="Session length (min)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the session, mountings, offsets and drift."),
    json_out: Path = typer.Option(None, "--json", help="Also write all figures to this JSON file."),
    nominal_subject: bool = typer.Option(False, "--nominal-subject", help="Calibrate against the nominal I-pose."),
) -> None:
    """Segment error per minute with and without drift correction, neutral-pose detection (thesis ch. 5)."""
    from imocap.bench import anatomy as an

    if minutes < 1:
        raise CliError("--minutes must be at least 1")
    an.main(minutes=minutes, seed=seed, json_path=json_out, nominal_subject=nominal_subject)


@bench_app.command("anatomy-calibration")
def anatomy_calibration(
    seeds: int = typer.Option(5, "--seeds", help="Random subjects/mountings (seeds 0..N-1)."),
) -> None:
    """Mountings recovered by the static and functional calibrations: noiseless, with sensor errors, sloppy I-pose."""
    from imocap.bench import anatomy_calibration as ac

    if seeds < 1:
        raise CliError("--seeds must be ≥ 1")
    ac.main(seeds=seeds)


@bench_app.command("pose")
def pose(
    mode: str = typer.Option("segments", "--mode", help="segments (ideal + noise, §7.6.1) or pipeline (raw → pose)."),
    model: Path = typer.Option(None, "--model", "-m", help="Model folder (default models/birae-6param)."),
    json_out: Path = typer.Option(None, "--json", help="Also write every figure to this JSON file."),
    limit: int = typer.Option(
        None, "--limit", help="At most N clips (default: all; pipeline: 16, spread over the set)."
    ),
    data: Path = typer.Option(None, "--data", help="Folder of .amc/.bvh[.xz] files (default: HDM05 test actors)."),
    mapping: Path = typer.Option(None, "--mapping", help="Joint-mapping JSON for --data (default: by joint names)."),
    rate: float = typer.Option(60.0, "--rate", help="segments: frame rate the model sees (60/k Hz: 30, 15, 6)."),
    window: str = typer.Option(None, "--window", help="Online PAST:FUTURE frames (e.g. 130:30; default offline)."),
    engine: str = typer.Option(
        "auto", "--engine", help="--window: stream (carry the LSTM state), window (recompute), auto (stream if any)."
    ),
    masks: str = typer.Option(
        "fixed", "--masks", help="stream engine: MC-dropout masks fixed per pass (fixed) or fresh per frame (frame)."
    ),
    samples: int = typer.Option(8, "--samples", "-M", help="MC-dropout passes."),
    seed: int = typer.Option(0, "--seed", help="Seed of the MC-dropout masks and the pipeline's synthesis."),
    train_data: Path = typer.Option(
        None, "--train-data", help="Built train split for the mean-pose baseline (default data_build/full/train.npz)."
    ),
    no_speed: bool = typer.Option(False, "--no-speed", help="Skip the serving-speed measurement."),
    magnetic: bool = typer.Option(
        False,
        "--magnetic",
        help="pipeline: Table 7.4 — strong indoor field + magnets near the sensors vs indoor, the 6-param model, "
        "the 3-param+rate model (--mag-model) and the automatic mode switch on the same clips.",
    ),
    mag_model: Path = typer.Option(
        None, "--mag-model", help="--magnetic: the magnetometer-free model (default models/birae-3param-rate)."
    ),
) -> None:
    """Pose accuracy (MPJAE per thesis group, SIP/angular error, jitter), σ calibration and speed, with baselines.

    Default data: the HDM05 test actors mm and tr (evaluation only: never tune on them)."""
    from imocap.bench import pose as bp
    from imocap.runtime.pose_model import ModelError

    win = None
    if window is not None:
        try:
            win = tuple(int(v) for v in window.split(":"))
        except ValueError:
            raise CliError(f"--window {window!r}: write PAST:FUTURE in frames, e.g. 130:30") from None
        if len(win) != 2 or win[0] < 1 or win[1] < 0:
            raise CliError(f"--window {window!r}: write PAST:FUTURE with PAST ≥ 1 and FUTURE ≥ 0, e.g. 130:30")
    if samples < 1 or (limit is not None and limit < 1):
        raise CliError("--samples and --limit must be ≥ 1")
    if mapping is not None and data is None:
        raise CliError("--mapping applies to --data DIR (the default test set needs none)")
    if magnetic:
        return _pose_magnetic(mode, data, rate, model, mag_model, limit, win, samples, seed, json_out)
    kwargs = {"train_data": train_data} if train_data is not None else {}
    try:
        bp.main(
            json_path=json_out, model_dir=model, mode=mode, data=data, mapping=mapping, limit=limit, rate_hz=rate,
            window=win, samples=samples, seed=seed, with_speed=not no_speed, engine=engine,
            masks=masks, **kwargs,
        )  # fmt: skip
    except (bp.BenchError, ModelError) as e:
        raise CliError(str(e)) from None


@bench_app.command("pose-finetune")
def pose_finetune(
    model: Path = typer.Option(..., "--model", "-m", help="A fine-tuned model folder (imocap train pose --finetune)."),
    samples: int = typer.Option(8, "--samples", "-M", help="MC-dropout passes."),
    seed: int = typer.Option(0, "--seed", help="Seed of the MC-dropout masks."),
    json_out: Path = typer.Option(None, "--json", help="Also write every figure to this JSON file."),
) -> None:
    """Base vs fine-tuned model on the held-out clips of the fine-tuning set (MPJAE per group, σ coverage, Spearman).

    The base model, the exercise folder and the held-out clips come from the model's model.json."""
    from imocap.bench import pose_finetune as pf
    from imocap.runtime.pose_model import ModelError

    if samples < 1:
        raise CliError("--samples must be ≥ 1")
    try:
        pf.main(model, json_path=json_out, samples=samples, seed=seed)
    except (pf.BenchError, ModelError) as e:
        raise CliError(str(e)) from None


def _pose_magnetic(mode, data, rate, model, mag_model, limit, window, samples, seed, json_out) -> None:
    from imocap.bench import pose as bp
    from imocap.bench import pose_magnetic as pm
    from imocap.runtime.pose_model import ModelError

    if mode != "pipeline" or data is not None or rate != 60.0:
        raise CliError("--magnetic runs with --mode pipeline on the default test clips at 60 Hz")
    try:
        pm.main(
            json_path=json_out, model_dir=model, mag_model_dir=mag_model, limit=limit, window=window,
            samples=samples, seed=seed,
        )  # fmt: skip
    except (bp.BenchError, ModelError) as e:
        raise CliError(str(e)) from None


@bench_app.command("mvnx")
def mvnx(file: Path = typer.Argument(..., help="An MVNX file (3 or 4) with sensor data and joint angles.")) -> None:
    """Our calibration + joint angles on an Xsens recording vs MVN's own (RMS per joint; real files you own)."""
    from imocap.bench import mvnx as bm

    try:
        bm.main(file)
    except bm.BenchError as e:
        raise CliError(str(e)) from None


def register(app: typer.Typer) -> None:
    app.add_typer(bench_app, name="bench")
