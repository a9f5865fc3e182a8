"""``imocap train``: train the pose model (torch, extra ``train``) and export it to ONNX."""

from __future__ import annotations

from pathlib import Path

import typer

from imocap.cli.errors import CliError

train_app = typer.Typer(help="Train models (needs torch: pip install -e '.\\[train]').", no_args_is_help=True)

_NO_TORCH = "training needs torch and onnx, which are not installed: pip install -e '.[train]'"


def _need_torch() -> None:
    try:
        import torch  # noqa: F401
    except ImportError as e:
        raise CliError(_NO_TORCH) from e


@train_app.command("pose")
def pose_cmd(
    config: Path = typer.Option(
        ..., "--config", "-c", help="Training config (JSON5), e.g. imocap/train/configs/birae-6param.json5."
    ),
    out: Path = typer.Option(
        None, "--out", "-o", help="Run folder (checkpoints, logs, model.pt); default runs/<model_id>."
    ),
    resume: bool = typer.Option(False, "--resume", help="Continue the run in --out from its last checkpoint."),
    data: Path = typer.Option(None, "--data", help="Builder output folder (overrides the config's 'data')."),
    threads: int = typer.Option(None, "--threads", help="torch threads (overrides the config's 'threads', default 2)."),
    no_progress: bool = typer.Option(False, "--no-progress", help="No progress bar (for logs)."),
) -> None:
    """Train a BiRAE pose model: pre-train on clean, fine-tune on augmented sensor orientations (thesis 7.5.5).

    Example: imocap train pose --config imocap/train/configs/birae-6param.json5 --out runs/birae-6param
    """
    _need_torch()
    from imocap.train.train import command_line, load_config, train

    if not config.exists():
        raise CliError(f"config {config} not found")
    cfg = load_config(config)
    if data is not None:
        cfg["data"] = str(data)
    if threads is not None:
        cfg["threads"] = threads
    out = out or Path("runs") / cfg["model_id"]
    try:
        summary = train(cfg, out, resume=resume, progress=not no_progress, command=command_line())
    except (FileExistsError, FileNotFoundError, ValueError) as e:
        raise CliError(str(e)) from e
    m = summary["val"]["aug"]
    typer.echo(
        "val (augmented inputs): MPJAE deg "
        + " ".join(f"{k} {v:.2f}" for k, v in m["mpjae_deg"].items())
        + f"; within 1 sigma {m['sigma']['within_1sigma']:.3f}"
    )
    typer.echo(f"model: {out / 'model.pt'}")


@train_app.command("export")
def export_cmd(
    run: Path = typer.Option(..., "--run", help="A training run folder (holds model.pt and summary.json)."),
    out: Path = typer.Option(..., "--out", "-o", help="Model folder to write model.onnx and model.json into."),
    int8: bool = typer.Option(False, "--int8", help="Ship the int8-quantized model (if it holds accuracy on val)."),
    golden: Path = typer.Option(
        None, "--golden", help="Also write golden ONNX I/O there (tests/golden/pose_model_io.npz)."
    ),
) -> None:
    """Export a trained run to ONNX (inputs x, mask; outputs mu, logsig) with its JSON sidecar.

    Example: imocap train export --run runs/birae-6param --out models/birae-6param
    --golden tests/golden/pose_model_io.npz
    """
    _need_torch()
    from imocap.train.ship import ship

    try:
        meta = ship(run, out, int8=int8, golden=golden)
    except FileNotFoundError as e:
        raise CliError(str(e)) from e
    typer.echo(
        f"{out / meta['file']}: {meta['bytes']} bytes, "
        f"torch vs onnxruntime max |diff| {meta['export_check']['max_abs_diff']:.2e}"
    )


def register(app: typer.Typer) -> None:
    app.add_typer(train_app, name="train")
