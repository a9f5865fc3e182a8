"""``imocap data``: the mocap catalog and the pose-training dataset builder."""

from __future__ import annotations

from pathlib import Path

import typer

from imocap.cli.errors import CliError

data_app = typer.Typer(help="Motion-capture data: list the clips, build training sets.", no_args_is_help=True)


@data_app.command("catalog")
def catalog_cmd() -> None:
    """Minutes of real mocap per split (HDM05 actors mm and tr are the test split)."""
    from imocap.core.mocap import catalog, split_minutes

    try:
        clips = catalog()
    except FileNotFoundError as e:
        raise CliError(str(e)) from e
    for split, minutes in split_minutes(clips).items():
        n = sum(c.split == split for c in clips)
        typer.echo(f"{split:5s} {n:4d} clips {minutes:7.2f} min")


@data_app.command("build")
def build_cmd(
    out: Path = typer.Option(Path("data_build"), "--out", "-o", help="Folder for <split>.npz and manifest.json."),
    seed: int = typer.Option(0, help="Master seed: the same seed builds the same files."),
    variants: int = typer.Option(1, help="Augmented variants per real clip (train/val), besides the original."),
    procedural_train: float = typer.Option(10.0, help="Minutes of procedural motion added to train."),
    procedural_val: float = typer.Option(2.0, help="Minutes of procedural motion added to val."),
    limit: int = typer.Option(None, help="At most this many real clips per split (quick builds)."),
    splits: str = typer.Option("train,val,test", help="Comma-separated splits to build."),
    no_mirror: bool = typer.Option(False, "--no-mirror", help="Do not mirror left/right in the variants."),
    prune_invalid: bool = typer.Option(
        False,
        "--prune-invalid",
        help="Cut out frames the joint-limit discriminators judge invalid (counts in the manifest).",
    ),
) -> None:
    """Turn real mocap plus procedural motion into train/val/test sequence sets with augmentations.

    Example: imocap data build --out data_build --limit 5 --procedural-train 1
    """
    from rich.progress import Progress

    from imocap.core.dataset.build import BuildConfig, build

    config = BuildConfig(
        seed=seed,
        variants=variants,
        mirror=not no_mirror,
        limit=limit,
        prune_invalid=prune_invalid,
        procedural_minutes={"train": procedural_train, "val": procedural_val, "test": 0.0},
    )
    with Progress() as bar:
        task = bar.add_task("clips", total=None)

        def progress(i: int, n: int, name: str) -> None:
            bar.update(task, completed=i, total=n, description=name[-40:])

        try:
            manifest = build(out, config, splits=tuple(s.strip() for s in splits.split(",")), progress=progress)
        except ValueError as e:
            raise CliError(str(e)) from e
    if not manifest["real_data"]:
        typer.echo("note: no shared mocap data found (set IMOCAP_DATA); built from procedural motion only")
    for split, entry in manifest["splits"].items():
        typer.echo(f"{split:5s} {entry['sequences']:5d} sequences {entry['minutes']:8.2f} min -> {out / entry['file']}")
        for source, c in entry.get("pruned", {}).items():
            typer.echo(
                f"      pruned {source}: {c['dropped_frames']} of {c['frames']} frames ({c['invalid_frames']} invalid)"
            )
    typer.echo(f"manifest: {out / 'manifest.json'}")


def register(app: typer.Typer) -> None:
    app.add_typer(data_app, name="data")
