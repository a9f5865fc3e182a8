"""``imocap calibrate``: offline calibration of many sensors on one rigid board (thesis ch. 3; docs/calibration.md)."""

from __future__ import annotations

import importlib
import time
from datetime import UTC, datetime
from pathlib import Path

import typer

from imocap.cli.errors import CliError

calibrate_app = typer.Typer(
    help=(
        "Calibrate every sensor on one rigid board from a 2–3 minute protocol (docs/calibration.md): "
        "'simulate' makes a board recording with known truth, 'run' writes the calibration file."
    ),
    no_args_is_help=True,
)

#: Calibration methods by name: "module:function" with the signature of imocap.core.calibration.methods
#: (rec, seg, MethodOptions) -> CalibrationResult, imported only when chosen.
METHODS: dict[str, str] = {
    "weak": "imocap.core.calibration.methods:calibrate_weak",
    "baseline": "imocap.core.calibration.baselines:calibrate_baseline",
    "two-tier": "imocap.train.calibration.method:calibrate",
    "two-tier-ii": "imocap.train.calibration.method:calibrate_model_ii",
}


def load_method(name: str):
    """The method function registered as name, or CliError naming the known ones / what is not installed."""
    if name not in METHODS:
        raise CliError(f"unknown --method '{name}' (known: {', '.join(METHODS)})")
    module, func = METHODS[name].split(":")
    try:
        return getattr(importlib.import_module(module), func)
    except ModuleNotFoundError as e:
        raise CliError(
            f"--method {name} needs {module}, which cannot be imported here ({e}); "
            "the two-tier model needs torch: pip install -e '.[train]'"
        ) from e
    except AttributeError as e:
        raise CliError(f"--method {name}: {module} has no function {func}") from e


@calibrate_app.command("simulate")
def simulate_cmd(
    out: Path = typer.Option(..., help="Board recording to write (.npz, the IMU recording format)."),
    truth: Path = typer.Option(None, help="Write the true calibration here (.json, the calibration file format)."),
    sensors: int = typer.Option(7, min=1, max=64, help="Sensors on the board."),
    seed: int = typer.Option(0, help="Seed of the true parameters, the mounting, the motion and the noise."),
    protocol: str = typer.Option(
        "board", help="'board' (protocols #1–#3), 'icosahedron' (20 positions, for baselines) or 'test'."
    ),
    without: list[str] = typer.Option(
        [], help="Leave out a protocol step of 'board': turns (#1), fall (#2) or positions (#3); repeatable."
    ),
    rate: float = typer.Option(100.0, help="Sample rate (Hz)."),
    noiseless: bool = typer.Option(False, help="Only the true S and b: no noise, drift or quantisation."),
    quick: bool = typer.Option(False, help="The shortest 'board' protocol (74 s: 3 faces, 2 falls, 7 positions)."),
) -> None:
    """Simulate a rigid board of sensors going through the calibration protocol, with known truth.

    Every sensor gets its own mounting rotation and random true S, b (the simulator's error model,
    docs/simulation.md). The same --seed and --sensors give the same truth for every --protocol, so a board
    recording, an icosahedron recording and a test set can be made for one experiment.

    Example: imocap calibrate simulate --sensors 7 --seed 0 --out board.npz --truth truth.json
    """
    from imocap.core.calibration.board_motion import ProtocolConfig
    from imocap.core.calibration.board_sim import NOISELESS, PROTOCOLS, STEPS, simulate_board, truth_calibration
    from imocap.core.calibration.triad import save_calibration

    if protocol not in PROTOCOLS:
        raise CliError(f"--protocol must be one of {', '.join(PROTOCOLS)}, not '{protocol}'")
    bad = set(without) - set(STEPS)
    if bad:
        raise CliError(f"--without takes {', '.join(STEPS)}; not {', '.join(sorted(bad))}")
    if out.suffix != ".npz":
        raise CliError(f"--out {out} must end in .npz (the recording format is npz)")
    if not 20.0 <= rate <= 2000.0:
        raise CliError(f"--rate {rate} Hz is outside 20–2000 Hz")
    kwargs = {"errors": NOISELESS} if noiseless else {}
    if quick:
        kwargs["config"] = ProtocolConfig.quick()
    rec = simulate_board(
        sensors, seed, protocol=protocol, steps=tuple(s for s in STEPS if s not in without), rate_hz=rate, **kwargs
    )
    rec.save(out)
    typer.echo(f"{sensors} sensors, {rec.n_samples / rate:.1f} s at {rate:g} Hz ({protocol}) -> {out}")
    if truth is not None:
        save_calibration(truth, truth_calibration(rec))
        typer.echo(f"true calibration -> {truth}")


def _load_recording(path: Path, what: str):
    from imocap.core.recording import Recording, RecordingError

    if not path.is_file():
        raise CliError(f"{what}: no file at {path}")
    try:
        return Recording.load(path)
    except RecordingError as e:
        raise CliError(str(e)) from e


@calibrate_app.command("run")
def run_cmd(
    recording: Path = typer.Option(..., help="Board recording (.npz IMU recording: protocols #1, #2 and #3)."),
    out: Path = typer.Option(..., help="Calibration file to write (.json; ingest/fusion --calibration read it)."),
    report: Path = typer.Option(None, help="Folder for report.json and report.png (norms before/after, σ)."),
    method: str = typer.Option("weak", help=f"Calibration method: {', '.join(METHODS)}."),
    positions: Path = typer.Option(
        None, help="A recording with ≥ 20 stable positions (icosahedron) for --method baseline's acc/mag."
    ),
    seed: int = typer.Option(0, help="Seed of the bootstrap draws."),
    learners: int = typer.Option(5, min=1, max=50, help="Weak learners per sensor."),
    field_ut: float = typer.Option(
        None, help="Local field intensity (µT) the magnetometers are scaled to (default: raw norm, or the simulator's)."
    ),
) -> None:
    """Calibrate every sensor of a board recording and write the calibration file (+ a report).

    The recording is segmented automatically (rests, level turns, free falls, transitions); a missing
    protocol step stops here with what to record, and nothing is written. The file holds S and b per
    triad (what ingest and fusion apply), sigma at rest and in motion, and the provenance.

    Example: imocap calibrate run --recording board.npz --out cal.json --report report/
    """
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from imocap import __version__
    from imocap.core.calibration.methods import MethodOptions
    from imocap.core.calibration.protocol_check import ProtocolMissing, check_protocol
    from imocap.core.calibration.result import save_result
    from imocap.core.calibration.segmentation import segment

    fn = load_method(method)
    if out.suffix != ".json":
        raise CliError(f"--out {out} must end in .json (the calibration file is JSON)")
    rec = _load_recording(recording, "--recording")
    pos = _load_recording(positions, "--positions") if positions is not None else None
    t0, cpu0 = time.perf_counter(), time.process_time()
    with Progress(
        TextColumn("{task.description}"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"), TimeElapsedColumn()
    ) as bar:
        task = bar.add_task("segmenting", total=1.0)
        seg = segment(rec.acc, rec.gyr, rec.mag, rec.rate_hz)
        try:
            check_protocol(rec.acc, seg)
            options = MethodOptions(
                seed=seed,
                n_learners=learners,
                field_ut=field_ut,
                positions=pos,
                progress=lambda f, m: bar.update(task, completed=f, description=m),
            )
            result = fn(rec, seg, options)
        except ProtocolMissing as e:
            raise CliError(f"{e}\nNothing was written.") from e
        except ValueError as e:
            raise CliError(f"calibration failed: {e}\nNothing was written.") from e
        bar.update(task, completed=1.0, description="done")
    result.provenance.update(
        recording=str(recording),
        protocol_steps=seg.counts(),
        time=datetime.now(UTC).isoformat(timespec="seconds"),
        software_version=__version__,
        wall_s=round(time.perf_counter() - t0, 2),
        cpu_s=round(time.process_time() - cpu0, 2),
    )
    if report is not None:
        _write_report(report, result, rec, seg)
    save_result(out, result)
    typer.echo(f"{len(result.sensors)} sensors ({method}, {result.provenance['cpu_s']} CPU-s) -> {out}")


def _write_report(folder: Path, result, rec, seg) -> None:
    import json

    from imocap.core.calibration.report import report_numbers
    from imocap.viz.calibration_report import plot_calibration_report

    folder.mkdir(parents=True, exist_ok=True)
    (folder / "report.json").write_text(json.dumps(report_numbers(result, rec, seg), indent=2))
    plot_calibration_report(result, rec, seg, folder / "report.png")
    typer.echo(f"report -> {folder / 'report.json'}, {folder / 'report.png'}")


def register(app: typer.Typer) -> None:
    app.add_typer(calibrate_app, name="calibrate")
