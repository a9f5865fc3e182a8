"""``imocap limits``: joint limits learned from motion capture (thesis ch. 6; docs/limits.md)."""

from __future__ import annotations

from pathlib import Path

import typer

from imocap.cli.errors import CliError

limits_app = typer.Typer(help="Joint limits learned from mocap: build the maps, check mocap against them.")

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


def register(app: typer.Typer) -> None:
    app.add_typer(limits_app, name="limits")
