"""``imocap fusion``: orientation of every sensor of a recording (EKF#2 of thesis ch. 4, or the EKF#1 baseline).

``imocap fusion run --input rec.npz --output est.npz [--filter ekf2|ekf1]`` reads the recording
format (docs/formats.md) and writes per sample and sensor ``q_world_from_sensor`` [T, S, 4] (ENU),
``cov`` [T, S, 3, 3] (rad², world-frame orientation error), ``gyro_bias`` [T, S, 3] (rad/s) and
``flags`` [T, S] (bitmask; ``flag_names`` lists the bits). The live service (``imocap fusion`` on
the bus) is a thin adapter over the same core and comes with the bus layer.
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

from imocap.cli.errors import CliError

fusion_app = typer.Typer(
    help="Sensor fusion: each sensor's orientation with its uncertainty (EKF#2, thesis ch. 4).",
    no_args_is_help=True,
)


@fusion_app.command("run")
def run(
    input: Path = typer.Option(..., "--input", "-i", help="Recording (npz: t_ns, sensors, acc, gyr, mag, rate_hz)."),
    output: Path = typer.Option(..., "--output", "-o", help="Estimate file to write (npz)."),
    filter: str = typer.Option("ekf2", "--filter", "-f", help="ekf2 (adaptive, default) or ekf1 (thesis baseline)."),
    calibration: Path = typer.Option(
        None, "--calibration", "-c", help="Calibration JSON (S, b per triad and sensor); absent sensors: identity."
    ),
    params: Path = typer.Option(
        None, "--params", help="JSON object of filter parameters to change (names and units: docs/fusion.md)."
    ),
) -> None:
    """Run the filter over a whole recording from its first sample and write the estimates."""
    import numpy as np
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from imocap.core.calibration.triad import CalibrationError
    from imocap.core.fusion.flags import Flag
    from imocap.core.fusion.params import Ekf1Params, Ekf2Params
    from imocap.core.fusion.run import run_recording
    from imocap.core.recording import Recording, RecordingError

    if filter not in ("ekf2", "ekf1"):
        raise CliError(f"--filter {filter!r}: choose ekf2 or ekf1")
    if output.suffix != ".npz":
        raise CliError(f"--output {output} must end in .npz")
    try:
        rec = Recording.load(input)
    except RecordingError as e:
        raise CliError(str(e)) from e
    p = Ekf2Params() if filter == "ekf2" else Ekf1Params()
    if params is not None:
        try:
            changes = json.loads(params.read_text())
            p = p.replace(**changes)
        except FileNotFoundError as e:
            raise CliError(f"--params {params}: no such file") from e
        except (json.JSONDecodeError, TypeError, AttributeError, ValueError) as e:
            raise CliError(f"--params {params}: must be a JSON object of {type(p).__name__} fields ({e})") from e
    with Progress(
        TextColumn("fusion"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"), TimeElapsedColumn()
    ) as bar:
        task = bar.add_task("fusion", total=max(rec.n_samples, 1))
        try:
            res = run_recording(
                rec,
                filter=filter,
                params=p,
                calibration=calibration,
                progress=lambda done, total: bar.update(task, completed=done),
            )
        except CalibrationError as e:
            raise CliError(str(e)) from e
    output.parent.mkdir(parents=True, exist_ok=True)
    with open(output, "wb") as f:
        np.savez_compressed(
            f,
            t_ns=rec.t_ns,
            sensors=np.array(rec.sensors),
            rate_hz=np.float64(rec.rate_hz),
            filter=np.array(filter),
            params_json=np.array(json.dumps(p.__dict__ if not hasattr(p, "to_dict") else p.to_dict())),
            flag_names=np.array(json.dumps({f.name: int(f) for f in Flag})),
            **res.arrays(),
        )
    gyro_only = float(np.mean((res.flags & int(Flag.HEADING_GYRO_ONLY)) != 0))
    bad = float(np.mean((res.flags & int(Flag.GYR_INVALID | Flag.ACC_INVALID | Flag.TIME_GAP)) != 0))
    typer.echo(
        f"wrote {output}: {rec.n_samples} samples × {len(rec.sensors)} sensors, filter {filter}; "
        f"heading by gyro only {100 * gyro_only:.1f} % of samples (where the field was judged disturbed), "
        f"gyro/acc invalid or gaps {100 * bad:.2f} %"
    )
    if rec.q_world_from_sensor is not None:
        _report_truth(rec, res)
        if calibration is None and rec.meta.get("truth_calibration"):
            typer.echo(
                "  (run without --calibration: this recording's sensors carry uncalibrated errors (S, b, iron); "
                "'imocap synth … --calibration-out cal.json' writes their true calibration for --calibration)"
            )


def _report_truth(rec, res) -> None:
    """Print the RMS error per sensor against the recording's ground truth (after the first 2 s of convergence)."""

    from imocap.core.fusion.metrics import rmse_deg

    skip = (rec.t_ns - rec.t_ns[0]) >= 2e9
    typer.echo("error against the recording's truth, RMS after the first 2 s (total / inclination / heading):")
    for k, name in enumerate(rec.sensors):
        e = rmse_deg(res.q_world_from_sensor[:, k], rec.q_world_from_sensor[:, k], skip)
        typer.echo(f"  {name:16s} {e['total']:6.2f}° / {e['inclination']:5.2f}° / {e['heading']:6.2f}°")
    pooled = rmse_deg(res.q_world_from_sensor[skip].reshape(-1, 4), rec.q_world_from_sensor[skip].reshape(-1, 4))
    typer.echo(f"  {'all':16s} {pooled['total']:6.2f}° / {pooled['inclination']:5.2f}° / {pooled['heading']:6.2f}°")


def register(app: typer.Typer) -> None:
    app.add_typer(fusion_app, name="fusion")
