"""``imocap limits``: joint limits learned from motion capture (thesis ch. 6; docs/limits.md)."""

from __future__ import annotations

from pathlib import Path

import typer

from imocap.cli.errors import CliError

limits_app = typer.Typer(
    help="Joint limits learned from mocap (docs/limits.md): build the maps, check mocap, report range of motion.",
    no_args_is_help=True,
)

#: Sequence-name prefixes of the HDM05 test actors, which must never shape the maps.
TEST_ACTOR_PREFIXES = ("hdm05/mm/", "hdm05/tr/")


def _training_poses(path: Path):
    import numpy as np

    if not path.is_file():
        raise CliError(f"no training split at {path}: build it with 'imocap data build --splits train'")
    with np.load(path) as z:
        if "joint_rotvec" not in z.files:
            raise CliError(f"{path} has no joint_rotvec array: is it a split written by 'imocap data build'?")
        names = [str(n) for n in z["seq_name"]] if "seq_name" in z.files else []
        leaked = [n for n in names if n.startswith(TEST_ACTOR_PREFIXES)]
        if leaked:
            raise CliError(
                f"{path} holds {len(leaked)} test-actor sequences (e.g. {leaked[0]}): the maps must not see them"
            )
        return z["joint_rotvec"]


@limits_app.command("build")
def build_cmd(
    data: Path = typer.Option(Path("data_build/full/train.npz"), help="Training split from 'imocap data build'."),
    out: Path = typer.Option(None, help="Maps file to write (default: the one shipped in imocap/core/limits/)."),
) -> None:
    """Build the swing occupancy and twist-bound maps of every limited joint from a training split.

    Example: imocap limits build --data data_build/full/train.npz
    """
    from imocap.core.limits.maps import DEFAULT_MAPS_PATH, build_maps

    out = out or DEFAULT_MAPS_PATH
    maps = build_maps(_training_poses(data))
    maps.save(out)
    typer.echo(f"{maps.frames} frames, {len(maps.joints)} joints -> {out} ({out.stat().st_size / 1024:.0f} KiB)")


MOCAP_SUFFIXES = (".amc", ".amc.xz", ".bvh", ".bvh.xz")


def _mocap_files(folder: Path) -> list[Path]:
    if not folder.is_dir():
        raise CliError(f"{folder} is not a folder of mocap files (.amc/.bvh, optionally .xz)")
    files = sorted(p for p in folder.rglob("*") if p.name.lower().endswith(MOCAP_SUFFIXES))
    if not files:
        raise CliError(f"no .amc or .bvh files under {folder}")
    return files


def _load_poses(files: list[Path], mapping: Path | None) -> tuple[list, list[str]]:
    """Joint rotations [T, 24, 3] of each readable file at 60 Hz, and 'file: reason' of the others."""
    from imocap.core.mocap import MappingError, load_motion

    poses, skipped = [], []
    for f in files:
        try:
            poses.append(load_motion(f, rate_hz=60.0, mapping=mapping).joint_rotvec)
        except (OSError, ValueError, KeyError, MappingError) as e:
            skipped.append(f"{f}: {e}")
    return poses, skipped


def _shipped_nets():
    """The shipped discriminators, or None before 'imocap train limits' has written them."""
    from imocap.core.limits.net import DEFAULT_NETS_PATH, LimitNets

    return LimitNets.load(DEFAULT_NETS_PATH) if DEFAULT_NETS_PATH.is_file() else None


@limits_app.command("check")
def check_cmd(
    data: Path = typer.Option(..., help="Folder of mocap files the importer reads (.amc/.bvh, optionally .xz)."),
    mapping: Path = typer.Option(None, help="Mapping file (JSON) for the skeleton; default: picked by joint names."),
    json_out: Path = typer.Option(..., "--json", help="Report to write (JSON)."),
    tolerance_deg: float = typer.Option(
        None, help="Tolerance of the maps in degrees (default: DEFAULT_TOLERANCE_DEG)."
    ),
    corrupt_deg: float = typer.Option(
        0.0, help="Turn every limited joint of every frame by this angle about a random axis first (evaluation)."
    ),
    seed: int = typer.Option(0, help="Seed of the --corrupt-deg axes."),
    maps_file: Path = typer.Option(None, "--maps", help="Maps file (default: the shipped one)."),
) -> None:
    """Fraction of frames of a mocap folder whose joints the learned limits judge valid, per joint and over all.

    JSON keys: joints.<name>.valid_fraction_map, all.valid_fraction_map (every joint and frame),
    all.frames_all_joints_valid; joints.<name>.valid_fraction_net and all.valid_fraction_net (the
    discriminators, 15 predicted joints, once trained); plus frames, files, skipped, tolerance_deg, corrupt_deg.
    Example: imocap limits check --data ../shared/data/mocap/hdm05/mm --json mm.json
    """
    import json

    import numpy as np

    from imocap.core.limits.check import corrupt_poses, merge_reports, valid_fractions
    from imocap.core.limits.maps import DEFAULT_MAPS_PATH, DEFAULT_TOLERANCE_DEG, LimitMaps

    tol = DEFAULT_TOLERANCE_DEG if tolerance_deg is None else tolerance_deg
    if tol < 0 or tol > 30:
        raise CliError(f"--tolerance-deg {tol} is outside 0–30°")
    try:
        maps = LimitMaps.load(maps_file or DEFAULT_MAPS_PATH)
    except (FileNotFoundError, ValueError) as e:
        raise CliError(str(e)) from e
    files = _mocap_files(data)
    poses, skipped = _load_poses(files, mapping)
    if not poses:
        raise CliError(f"none of the {len(files)} files under {data} could be read; first: {skipped[0]}")
    frames = np.concatenate(poses)
    if corrupt_deg:
        frames = corrupt_poses(frames, maps.joints, corrupt_deg, seed)
    report = valid_fractions(maps.joints, maps.valid_poses(frames, tol))
    nets = _shipped_nets()
    if nets is not None:
        report = merge_reports(report, valid_fractions(nets.joints, nets.valid_poses(frames), "valid_fraction_net"))
    report.update(frames=len(frames), files=len(poses), skipped=skipped, tolerance_deg=tol, corrupt_deg=corrupt_deg)
    json_out.write_text(json.dumps(report, indent=2))
    typer.echo(
        f"{len(frames)} frames from {len(poses)} files ({len(skipped)} skipped): "
        f"{100 * report['all']['valid_fraction_map']:.2f} % of joint-frames valid, "
        f"{100 * report['all']['frames_all_joints_valid']:.2f} % of frames all-valid -> {json_out}"
    )


@limits_app.command("report")
def report_cmd(
    input_file: Path = typer.Option(..., "--input", help="Pose file (npz with joint_rotvec [T, 24, 3] rad)."),
    json_out: Path = typer.Option(Path("limits_report.json"), "--json", help="Report to write (JSON)."),
    png: Path = typer.Option(Path("limits_report.png"), help="Swing maps with the session's trajectory (PNG)."),
    tolerance_deg: float = typer.Option(None, help="Tolerance of the normal range (°; default 5)."),
) -> None:
    """Range of motion per predicted joint (degrees, named components) and the fraction of frames
    outside the learned normal range, as JSON, plus a PNG of each joint's swing map and trajectory.

    Example: imocap limits report --input pose.npz --json rom.json --png rom.png
    """
    import json

    import numpy as np

    from imocap.core.body.joints import MAJOR_JOINTS
    from imocap.core.limits.maps import DEFAULT_TOLERANCE_DEG, LimitMaps
    from imocap.core.limits.rom import range_of_motion
    from imocap.viz.limits import swing_maps_png

    if not input_file.is_file():
        raise CliError(f"--input {input_file} not found")
    try:
        with np.load(input_file) as z:
            poses = z["joint_rotvec"]
    except (OSError, ValueError, KeyError) as e:
        raise CliError(f"{input_file} is not a pose file with joint_rotvec ({e})") from e
    tol = DEFAULT_TOLERANCE_DEG if tolerance_deg is None else tolerance_deg
    maps = LimitMaps.load()
    joints = tuple(MAJOR_JOINTS)
    try:
        rom = range_of_motion(poses, maps, joints, tol)
    except ValueError as e:
        raise CliError(f"{input_file}: {e}") from e
    json_out.write_text(json.dumps({"frames": len(poses), "tolerance_deg": tol, "joints": rom}, indent=2))
    swing_maps_png(poses, maps, joints, png)
    worst = max(rom, key=lambda n: rom[n]["fraction_outside_normal_range"])
    typer.echo(
        f"{len(poses)} frames: most outside the normal range: {worst} "
        f"{100 * rom[worst]['fraction_outside_normal_range']:.1f} % -> {json_out}, {png}"
    )


def register(app: typer.Typer) -> None:
    app.add_typer(limits_app, name="limits")
