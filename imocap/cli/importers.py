"""``imocap import mvnx FILE.mvnx --out DIR``: an Xsens MVN recording as our files (imocap.core.mvnx)."""

from __future__ import annotations

from pathlib import Path

import typer

from imocap.cli.errors import CliError

import_app = typer.Typer(help="Import recordings of other systems (Xsens MVNX).", no_args_is_help=True)


@import_app.command("mvnx")
def mvnx(
    file: Path = typer.Argument(..., help="An MVNX file (version 3 or 4) exported from Xsens MVN."),
    out: Path = typer.Option(..., "--out", "-o", help="Folder for orientations.npz, sensors17.npz, mvn_reference.npz."),
) -> None:
    """Sensor orientations (ENU), rates and accelerations for anatomy/pose, and MVN's segments and joint angles."""
    from imocap.core.mvnx.convert import import_mvnx
    from imocap.core.mvnx.reader import MvnxError, read_mvnx

    if not file.is_file():
        raise CliError(f"{file} does not exist or is not a file: give an .mvnx export")
    try:
        m = read_mvnx(file)
        written = import_mvnx(m, out)
    except MvnxError as e:
        raise CliError(str(e)) from None
    T = len(m.t_ns)
    print(
        f"mvnx {file}: version {m.version}, {T} frames at {m.frame_rate:g} Hz "
        f"({(m.t_ns[-1] - m.t_ns[0]) * 1e-9:.1f} s), {len(m.sensors)} sensors, {len(m.segments)} segments, "
        f"{len(m.joints)} joints{'' if m.joint_angle_deg is not None else ' (no joint angles in the file)'}"
    )
    for k, p in written.items():
        print(f"  {k}: {p}")
    if "orientations" in written:
        print(f"  next: imocap anatomy run --input {written['orientations']} --output seg.npz")


def register(app: typer.Typer) -> None:
    app.add_typer(import_app, name="import")
