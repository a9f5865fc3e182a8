"""``imocap plot``: render motions and IMU recordings to PNG."""

from __future__ import annotations

from pathlib import Path

import typer

from imocap.cli.errors import CliError

plot_app = typer.Typer(
    help="Render a motion, an IMU recording, a fusion result or a pose file to PNG.", no_args_is_help=True
)


@plot_app.command("motion")
def plot_motion(
    source: str = typer.Argument(..., help="Procedural motion name (e.g. walk) or a mocap file (.amc/.bvh[.xz])."),
    out: Path = typer.Option(Path("motion.png"), "--out", "-o", help="PNG file to write."),
    kind: str = typer.Option("skeleton", help="'skeleton' (stick-figure frames) or 'angles' (joint-angle curves)."),
    seconds: float = typer.Option(5.0, help="Length of a procedural motion, or the part of a file to draw (s)."),
    frames: int = typer.Option(6, help="Number of stick-figure frames (kind=skeleton)."),
    seed: int = typer.Option(0, help="Seed of a procedural motion."),
) -> None:
    """Draw skeleton frames or joint-angle curves of a motion."""
    from imocap.core.sources import MotionSourceError, load_motion_source
    from imocap.viz import plots

    try:
        motion = load_motion_source(source, seconds=seconds, seed=seed)
    except MotionSourceError as e:
        raise CliError(str(e)) from e
    if kind == "skeleton":
        path = plots.plot_skeleton_frames(motion, out, n_frames=frames)
    elif kind == "angles":
        path = plots.plot_joint_angles(motion, out)
    else:
        raise CliError(f"--kind must be 'skeleton' or 'angles', not '{kind}'")
    typer.echo(f"wrote {path}")


@plot_app.command("imu")
def plot_imu_cmd(
    recording: Path = typer.Argument(..., help="IMU recording (.npz, see docs/formats.md)."),
    out: Path = typer.Option(Path("imu.png"), "--out", "-o", help="PNG file to write."),
    seconds: float = typer.Option(None, help="Draw only the first SECONDS of the recording."),
) -> None:
    """Draw every sensor's accelerometer, gyroscope and magnetometer signals."""
    from imocap.core.recording import Recording, RecordingError
    from imocap.viz import plots

    try:
        rec = Recording.load(recording)
    except RecordingError as e:
        raise CliError(str(e)) from e
    typer.echo(f"wrote {plots.plot_imu(rec, out, seconds=seconds)}")


@plot_app.command("estimate")
def plot_estimate_cmd(
    estimate: Path = typer.Argument(..., help="Fusion result (.npz from 'imocap fusion run')."),
    out: Path = typer.Option(Path("estimate.png"), "--out", "-o", help="PNG file to write."),
) -> None:
    """Draw every sensor's estimated orientation, its 1-σ and the filter's flags over time."""
    import json

    from imocap.core.recording import RecordingError, load_npz
    from imocap.viz import plots

    if not estimate.exists():
        raise CliError(f"no file at {estimate}")
    try:
        d = load_npz(estimate, "fusion result", RecordingError)
    except RecordingError as e:
        raise CliError(str(e)) from None
    with d:
        need = ("t_ns", "sensors", "q_world_from_sensor", "flags")
        if any(k not in d.files for k in need):
            raise CliError(
                f"{estimate} is not a fusion result (needs {', '.join(need)}; 'imocap fusion run' writes one)"
            )
        names = json.loads(str(d["flag_names"])) if "flag_names" in d.files else {}
        cov = d["cov"] if "cov" in d.files else None
        path = plots.plot_estimate(d["t_ns"], list(d["sensors"]), d["q_world_from_sensor"], cov, d["flags"], names, out)
    typer.echo(f"wrote {path}")


@plot_app.command("pose")
def plot_pose_cmd(
    pose: Path = typer.Argument(..., help="Pose file (.npz from 'imocap pose run' or 'imocap pipeline run')."),
    out: Path = typer.Option(Path("pose.png"), "--out", "-o", help="PNG file to write."),
    frames: int = typer.Option(6, "--frames", help="Number of skeleton frames."),
) -> None:
    """Draw skeleton frames with each joint's total σ, and knee/hip/elbow angles over time with ±1σ bands."""
    import numpy as np

    from imocap.core.pose.pose_file import load_pose
    from imocap.viz import plots

    if frames < 1:
        raise CliError("--frames must be ≥ 1")
    try:
        d = load_pose(pose)
    except ValueError as e:
        raise CliError(str(e)) from None
    if len(d["t_ns"]) == 0:
        raise CliError(f"{pose} has no frames to draw")
    sigma = np.sqrt(d["sigma_aleatoric"] ** 2 + d["sigma_epistemic"] ** 2)
    title = f"{pose.name} (model {d['model_id']})" if "model_id" in d else pose.name
    path = plots.plot_pose(
        d["t_ns"], d["joint_rotvec"], sigma, out, truth_joint_rotvec=d.get("truth_joint_rotvec"), n_frames=frames,
        title=title,
    )  # fmt: skip
    typer.echo(f"wrote {path}")


def register(app: typer.Typer) -> None:
    app.add_typer(plot_app, name="plot")
