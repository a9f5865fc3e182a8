"""``imocap pose``: full-body pose with per-joint σ from segment orientations (BiRAE, thesis ch. 7).

``imocap pose run --input seg.npz --output pose.npz [--model DIR] [--samples M] [--mode offline|online]``
reads a segment file (npz: ``t_ns`` [T] int64 ns, ``sensors`` [K] names, ``q_world_from_segment``
[T, K, 4], optional ``sigma`` [T, K] rad and ``stale`` [T, K] bool) and writes ``t_ns`` [T],
``joint_rotvec`` [T, 24, 3] rad (SMPL exp-maps), ``sigma_aleatoric`` and ``sigma_epistemic`` [T, 24, 3]
rad, ``flags`` [T] (PoseFlag bits), ``uncertain_joints`` [T] (bit per joint) and ``model_id``.
``imocap pose serve`` is the live service (services/pose/README.md).
"""

from __future__ import annotations

from pathlib import Path

import typer

from imocap.cli.errors import CliError

pose_app = typer.Typer(
    help="Full-body pose with aleatoric and epistemic σ from six segment orientations (BiRAE, thesis ch. 7).",
    no_args_is_help=True,
)

SEGMENT_KEYS = ("t_ns", "sensors", "q_world_from_segment")


def read_segments(path: Path):
    """(t_ns [T], sensors [K], q [T, K, 4], sigma [T, K] | None, stale [T, K] | None) of a segment file;
    CliError saying what is wrong."""
    import zipfile

    import numpy as np

    if not path.is_file():
        raise CliError(f"--input {path} does not exist")
    try:
        with np.load(path, allow_pickle=False) as z:
            if not isinstance(z, np.lib.npyio.NpzFile):
                raise CliError(f"--input {path} is a single .npy array, not an npz segment file")
            data = {k: z[k] for k in z.files}
    except CliError:
        raise
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as e:
        raise CliError(
            f"--input {path} is not an npz segment file (numpy cannot read it as one: {type(e).__name__})"
        ) from None
    missing = [k for k in SEGMENT_KEYS if k not in data]
    if missing:
        raise CliError(
            f"--input {path} lacks {', '.join(missing)} (a segment file has t_ns [T], sensors [K], "
            f"q_world_from_segment [T, K, 4], optional sigma and stale [T, K]; it has: {', '.join(sorted(data))})"
        )
    t = np.asarray(data["t_ns"])
    sensors = [str(s) for s in np.atleast_1d(data["sensors"])]
    q = np.asarray(data["q_world_from_segment"], dtype=float)
    T, K = t.shape[0] if t.ndim == 1 else -1, len(sensors)
    if t.ndim != 1 or T == 0:
        raise CliError(f"--input {path}: t_ns must be a non-empty [T] array (shape {t.shape})")
    if q.shape != (T, K, 4):
        raise CliError(f"--input {path}: q_world_from_segment has shape {q.shape}, expected [T, K, 4] = {(T, K, 4)}")
    extra = {}
    for k, dtype in (("sigma", float), ("stale", bool)):
        if k in data:
            a = np.asarray(data[k], dtype=dtype)
            if a.shape != (T, K):
                raise CliError(f"--input {path}: {k} has shape {a.shape}, expected [T, K] = {(T, K)}")
            extra[k] = a
        else:
            extra[k] = None
    return t.astype(np.int64), sensors, q, extra["sigma"], extra["stale"]


ENGINE_HELP = "online: stream (carry the LSTM state between calls), window (recompute it), auto (stream if any)."


def engines(model, samples: int, engine: str):
    """(window engine, online engine) of ``model`` with M = ``samples``; CliError for a bad ``--engine``."""
    from imocap.runtime.pose_model import ModelError
    from imocap.runtime.pose_model import engine as make_engine

    try:
        return make_engine(model, samples, "window"), make_engine(model, samples, engine)
    except ModelError as e:
        raise CliError(f"--engine: {e}") from None


@pose_app.command("run")
def run(
    input: Path = typer.Option(..., "--input", "-i", help="Segment file (npz: t_ns, sensors, q_world_from_segment)."),
    output: Path = typer.Option(..., "--output", "-o", help="Pose file to write (npz)."),
    model: Path = typer.Option(None, "--model", "-m", help="Model folder (default models/birae-6param)."),
    samples: int = typer.Option(8, "--samples", "-M", help="MC-dropout passes (1: deterministic, no epistemic σ)."),
    mode: str = typer.Option("offline", "--mode", help="offline (whole sequence, both ways) or online (as served)."),
    hop: int = typer.Option(5, "--hop", help="online: frames per model call."),
    past: int = typer.Option(130, "--past", help="online: window frames at or before each output frame."),
    future: int = typer.Option(30, "--future", help="online: window frames after each output frame."),
    engine: str = typer.Option("auto", "--engine", help=ENGINE_HELP),
    seed: int = typer.Option(0, "--seed", help="Seed of the MC-dropout masks."),
    threads: int = typer.Option(1, "--threads", help="onnxruntime threads."),
) -> None:
    """Predict the pose of every frame of a segment file and write it with its σ."""

    from imocap.core.pose.features import FeatureError
    from imocap.core.pose.online import OnlineScheduler, PoseFrames, WindowParams, offline_frames
    from imocap.runtime.pose_model import DEFAULT_MODEL_DIR, ModelError, PoseModel

    if output.suffix != ".npz":
        raise CliError(f"--output {output} must end in .npz")
    if mode not in ("offline", "online"):
        raise CliError(f"--mode {mode!r}: choose offline or online")
    if samples < 1:
        raise CliError("--samples must be ≥ 1")
    t, sensors, q, sigma, stale = read_segments(input)
    try:
        m = PoseModel.load(model or DEFAULT_MODEL_DIR, threads=threads, seed=seed)
    except ModelError as e:
        raise CliError(str(e)) from None
    est, online = engines(m, samples, engine)
    try:
        if mode == "offline":
            fr = offline_frames(
                "file", t, q, sensors, est, kind=m.card.input_kind, rate_hz=m.card.rate_hz, stale=stale, sigma=sigma
            )
        else:
            try:
                params = WindowParams(past=past, future=future, hop=hop, samples=samples)
            except ValueError as e:
                raise CliError(str(e)) from None
            sched = OnlineScheduler(online, params, kind=m.card.input_kind, rate_hz=m.card.rate_hz)
            sched.push("file", t, q, sensors, stale=stale, sigma=sigma)
            fr = PoseFrames.concat([p for p in (sched.step().get("file"), sched.flush("file")) if p is not None])
    except FeatureError as e:
        raise CliError(f"--input {input}: {e}") from None
    from imocap.core.pose.pose_file import save_pose

    save_pose(output, fr, m.model_id)
    typer.echo(
        f"pose: {len(fr)} frame(s) of {input} → {output} ({mode}, M={samples}, model {m.model_id}"
        f"{'' if m.card.trained else ', UNTRAINED'})"
    )


def serve(
    router: str = typer.Option(None, "--router", help="Router endpoint (default IMOCAP_ROUTER or tcp/127.0.0.1:7447)."),
    model: str = typer.Option(None, "--model", "-m", help="Model folder (default models/birae-6param)."),
    mag_model: str = typer.Option(
        None,
        "--mag-model",
        help="Magnetometer-free model for subjects whose magnetometers fusion flags disturbed "
        "(e.g. models/birae-3param-rate; default none: off, it measured worse, services/pose/README.md).",
    ),
    samples: int = typer.Option(None, "--samples", "-M", help="MC-dropout passes per window (default 8)."),
    hop: int = typer.Option(None, "--hop", help="Frames per model call and subject (default 5)."),
    past: int = typer.Option(None, "--past", help="Window frames at or before an output frame (default 130)."),
    future: int = typer.Option(None, "--future", help="Window frames after it (default 30: 0.5 s at 60 Hz)."),
    shard: str = typer.Option(None, "--shard", help="Replica i of n, 'i/n' (default IMOCAP_POSE_SHARD or 0/1)."),
    subjects: str = typer.Option(
        None, "--subjects", help="Subjects to subscribe, comma-separated '<site>/<person>' patterns (default '*/*')."
    ),
    threads: int = typer.Option(None, "--threads", help="onnxruntime intra-op threads (default 1)."),
    idle: float = typer.Option(None, "--idle", help="Flush and forget a subject silent this long, s (default 2)."),
    config: str = typer.Option(None, "--config", "-c", help="json5 file with 'bus' and 'pose' sections."),
    instance: str = typer.Option(None, "--instance", help="Instance name (default IMOCAP_INSTANCE or host-pid)."),
    seconds: float = typer.Option(None, "--seconds", help="Stop after this long (default: until Ctrl-C / SIGTERM)."),
    verbose: bool = typer.Option(False, "--verbose", "-v"),
) -> None:
    """Serve poses live: mocap/<subject>/segments → mocap/<subject>/pose, one PoseFrame per frame.

    Every due subject of this replica runs in one onnxruntime call (subjects × M rows); replicas
    split the subjects by a stable hash of the subject id (--shard 0/2, --shard 1/2).
    """
    from imocap.bus.config import ConfigError, bus_config, config_path, read_file
    from imocap.bus.session import BusError, Stopped
    from imocap.cli._proc import setup_logging
    from services.pose.config import load_pose_config
    from services.pose.service import PoseService

    setup_logging(verbose)
    try:
        path = config_path(config)
        doc = read_file(path)
        bus = bus_config(doc, router=router)
        cfg = load_pose_config(
            doc,
            shard=shard,
            subjects=subjects,
            model=model,
            samples=samples,
            hop=hop,
            past=past,
            future=future,
            threads=threads,
            idle_s=idle,
            source_file=path,
            mag_model=mag_model,
        )
        PoseService(cfg, bus, instance=instance).run(seconds)
    except (ConfigError, BusError) as e:
        raise CliError(str(e).removeprefix("pose: ")) from None
    except Stopped:
        return


pose_app.command("serve")(serve)


def register(app: typer.Typer) -> None:
    app.add_typer(pose_app, name="pose")
