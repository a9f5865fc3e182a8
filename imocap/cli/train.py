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
        None,
        "--config",
        "-c",
        help="Training config (JSON5), e.g. imocap/train/configs/birae-6param.json5; "
        "with --finetune default imocap/train/configs/finetune.json5.",
    ),
    out: Path = typer.Option(
        None, "--out", "-o", help="Run folder (checkpoints, logs, model.pt); default runs/<model_id>."
    ),
    resume: bool = typer.Option(False, "--resume", help="Continue the run in --out from its last checkpoint."),
    data: Path = typer.Option(
        None,
        "--data",
        help="Builder output folder (overrides the config's 'data'); with --finetune the exercise set: "
        "a folder of mocap files (.amc with its .asf, .bvh; .xz too).",
    ),
    threads: int = typer.Option(None, "--threads", help="torch threads (overrides the config's 'threads', default 2)."),
    no_progress: bool = typer.Option(False, "--no-progress", help="No progress bar (for logs)."),
    finetune: Path = typer.Option(
        None,
        "--finetune",
        help="Adapt this model folder (model.onnx + model.json, e.g. models/birae-6param) to --data.",
    ),
    steps: int = typer.Option(None, "--steps", help="--finetune: fine-tuning steps (config: 400)."),
    lr: float = typer.Option(None, "--lr", help="--finetune: learning rate (config: 1e-4, a tenth of training's)."),
    include: list[str] = typer.Option(
        None, "--include", help="--finetune: only files matching this glob, e.g. '*squat*' (repeatable)."
    ),
    mapping: Path = typer.Option(None, "--mapping", help="--finetune: joint-mapping JSON for --data."),
    holdout_every: int = typer.Option(3, "--holdout-every", help="--finetune: hold out every k-th clip per activity."),
    model_out: Path = typer.Option(None, "--model-out", help="--finetune: model folder to write; default <out>/model."),
    model_id: str = typer.Option(None, "--model-id", help="--finetune: id of the new model; default <base>-ft-<DIR>."),
    replay: Path = typer.Option(
        None, "--replay", help="--finetune: mix in the base's training data (a built train.npz) against forgetting."
    ),
    replay_minutes: float = typer.Option(None, "--replay-minutes", help="--finetune: minutes of --replay (config: 3)."),
) -> None:
    """Train a BiRAE pose model: pre-train on clean, fine-tune on augmented sensor orientations (thesis 7.5.5).

    Example: imocap train pose --config imocap/train/configs/birae-6param.json5 --out runs/birae-6param

    With --finetune MODEL --data DIR: adapt a shipped model to an exercise set captured optically (thesis
    7.6.8). DIR's clips are split by clip into fine-tuning, validation and held-out parts (every k-th
    clip of each activity held out, deterministic; imocap/train/finetune.py), the model is fine-tuned
    with this trainer, exported to --model-out (model card: "fine-tuned from <model_id> on <DIR>"), and
    scored before/after on the held-out part. Example:
    imocap train pose --finetune models/birae-6param --data ../shared/data/mocap/hdm05/dg --include '*squat*'
    """
    _need_torch()
    if finetune is not None:
        ft = dict(steps=steps, lr=lr, threads=threads, include=include or None, mapping=mapping, resume=resume,
                  holdout_every=holdout_every, model_out=model_out, model_id=model_id, replay=replay,
                  replay_minutes=replay_minutes, progress=not no_progress)  # fmt: skip
        _finetune(finetune, data, config, out, ft)
        return
    from imocap.train.train import command_line, load_config, train

    if config is None:
        raise CliError("give --config FILE (a training config) or --finetune MODEL --data DIR")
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


def _finetune(model: Path, data: Path | None, config: Path | None, out: Path | None, options: dict) -> None:
    from imocap.train.finetune import DEFAULT_CONFIG, FinetuneError, finetune
    from imocap.train.train import command_line

    if data is None:
        raise CliError("--finetune needs --data DIR: the exercise set (a folder of .amc/.bvh files)")
    if config is not None and not config.exists():
        raise CliError(f"config {config} not found")
    try:
        r = finetune(model, data, out, config_path=config or DEFAULT_CONFIG, command=command_line(), **options)
    except (FinetuneError, FileExistsError, FileNotFoundError) as e:
        raise CliError(str(e)) from e
    from imocap.bench.pose_finetune import markdown

    typer.echo(markdown(r))
    typer.echo(f"model: {r['model_dir']}")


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


@train_app.command("export-stream")
def export_stream_cmd(
    run: Path = typer.Option(..., "--run", help="The training run of the model (holds model.pt)."),
    model: Path = typer.Option(..., "--model", "-m", help="The model folder exported from that run (model.json)."),
) -> None:
    """Add the streaming graph (stream.onnx: forward LSTM state carried between calls) to an exported model.

    `imocap train export` writes it already; this adds it to a folder exported before it existed, after
    checking that the run is the folder's model. Example:
    imocap train export-stream --run runs/birae-6param --model models/birae-6param
    """
    _need_torch()
    from imocap.train.stream import add_stream
    from imocap.train.train import load_trained

    if not (run / "model.pt").is_file():
        raise CliError(f"{run / 'model.pt'} not found: give the run folder the model was exported from")
    if not (model / "model.json").is_file():
        raise CliError(f"{model / 'model.json'} not found: give a model folder (imocap train export --out)")
    try:
        entry = add_stream(load_trained(run / "model.pt")[0], model)
    except ValueError as e:
        raise CliError(str(e)) from e
    typer.echo(
        f"{model / entry['file']}: {entry['bytes']} bytes, "
        f"vs model.onnx max |diff| {entry['check']['max_abs_diff']:.2e}"
    )


@train_app.command("calibrate-sigma")
def calibrate_sigma_cmd(
    model: Path = typer.Option(..., "--model", "-m", help="The model folder whose σ to calibrate (model.json)."),
    data: Path = typer.Option(
        Path("data_build/full/val.npz"), "--data", help="A built VALIDATION split (never the test actors)."
    ),
    samples: int = typer.Option(8, "--samples", "-M", help="MC-dropout passes, as the service runs."),
    masks: str = typer.Option("fixed", "--masks", help="Stream engine masks, as the service runs (fixed|frame)."),
) -> None:
    """Fit one σ factor per predicted joint on the validation split so that 68.3 % of its errors fall within
    1σ, and write it into model.json (sigma_calibration), which serving applies. Needs no torch.

    Example: imocap train calibrate-sigma --model models/birae-6param --data data_build/full/val.npz
    """
    from imocap.runtime.pose_model import ModelError
    from imocap.train.sigma_calibration import calibrate

    if not data.is_file():
        raise CliError(f"--data {data} not found: build the splits first (imocap data build --out data_build/full)")
    if samples < 1:
        raise CliError("--samples must be ≥ 1")
    try:
        e = calibrate(model, data, samples=samples, masks=masks)
    except (ModelError, ValueError, KeyError) as err:
        raise CliError(f"{err}") from None
    typer.echo(
        f"{model / 'model.json'}: σ factors {min(e['scale']):.2f}–{max(e['scale']):.2f} "
        f"from {e['fitted_on']['frames']} frames; within 1σ on {data}: "
        f"{e['within_1sigma_before']:.1%} → {e['within_1sigma_after']:.1%}"
    )


@train_app.command("limits")
def limits_cmd(
    out: Path = typer.Option(None, help="Weights (npz) to write; default: imocap/core/limits/nets.npz."),
    report: Path = typer.Option(None, help="Per-joint report (JSON): hidden size, val accuracy, test rates."),
    joints: str = typer.Option("major", help="'major' (the 15 the pose model predicts) or 'all' (23)."),
    ensemble: int = typer.Option(2, help="MLPs per hidden size and joint; the best on val ships (thesis: 20)."),
    samples: int = typer.Option(20_000, help="Balanced labelled points per joint (split 70/15/15)."),
    seed: int = typer.Option(0, help="Seed of the labels and of the initialisations."),
    threads: int = typer.Option(1, help="torch CPU threads."),
) -> None:
    """Train one small MLP per joint on synthetic labels from the joint-limit maps (thesis §6.5.2).

    Hidden sizes 4/8/16/32 are compared; weights are exported as plain numpy (no torch at run time).
    Example: imocap train limits --report limits_nets.json
    """
    import json

    import torch

    from imocap.core.body.joints import MAJOR_JOINTS
    from imocap.core.limits.axes import LIMITED_JOINTS
    from imocap.core.limits.maps import LimitMaps
    from imocap.core.limits.net import DEFAULT_NETS_PATH
    from imocap.train.limits import LimitTrainParams, train_limits

    if joints not in ("major", "all"):
        raise CliError(f"--joints {joints!r}: use 'major' or 'all'")
    if ensemble < 1 or samples < 100:
        raise CliError("--ensemble must be ≥ 1 and --samples ≥ 100")
    torch.set_num_threads(threads)
    chosen = tuple(MAJOR_JOINTS) if joints == "major" else LIMITED_JOINTS
    params = LimitTrainParams(ensemble=ensemble, samples=samples, seed=seed)

    def progress(i: int, n: int, name: str, r: dict) -> None:
        typer.echo(
            f"[{i}/{n}] {name:15s} h={r['hidden']:2d} accuracy {r['accuracy']:.3f} "
            f"false valid {r['false_valid']:.3f} false invalid {r['false_invalid']:.3f}"
        )

    try:
        nets, rep = train_limits(LimitMaps.load(), chosen, params, progress)
    except (FileNotFoundError, ValueError) as e:
        raise CliError(str(e)) from e
    out = out or DEFAULT_NETS_PATH
    nets.save(out)
    if report:
        report.write_text(json.dumps({"params": params.__dict__, "joints": rep}, indent=2))
    typer.echo(f"{len(nets.joints)} discriminators -> {out}")


def register(app: typer.Typer) -> None:
    app.add_typer(train_app, name="train")
