"""``imocap synth``: synthesize a six-sensor MIMU recording (npz) from a motion, with ground truth."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from imocap.cli.errors import CliError


def synth(
    motion: str = typer.Option(
        ..., "--motion", "-m", help="Procedural motion name (walk, squat, ...) or a mocap file (.amc/.bvh[.xz])."
    ),
    seconds: float = typer.Option(10.0, "--seconds", "-s", help="Length of the recording (s)."),
    rate: float = typer.Option(100.0, "--rate", "-r", help="Accelerometer/gyroscope sample rate (Hz), e.g. 60–1000."),
    out: Path = typer.Option(Path("rec.npz"), "--out", "-o", help="Recording file to write (npz, docs/formats.md)."),
    part: str = typer.Option(
        "icm20602", "--part", help="Sensor part: icm20602 (ICM-20602 + MMC3416, thesis §3.4.3) or mpu9150."
    ),
    errors: bool = typer.Option(
        True,
        "--errors/--no-errors",
        help="Sensor errors (S, biases, noise, drift, temperature, quantisation, timing) or ideal signals.",
    ),
    environment: str = typer.Option(
        "homogeneous",
        "--environment",
        "-e",
        help="Magnetic environment: homogeneous, indoor (field varies along the walk), magnet (thesis §4.6 exp. 4: "
        "ferrous block and magnet brought close), indoor+magnet, floor (indoor plus the reinforcement mesh under "
        "the floor: the field near the feet differs from the pelvis'), or floor+magnet.",
    ),
    seed: int = typer.Option(0, "--seed", help="Seed of every random draw (motion, errors, environment)."),
    mag_rate: float = typer.Option(
        None, "--mag-rate", help="Magnetometer rate (Hz); default: the part's (500 Hz icm20602, 100 Hz mpu9150)."
    ),
    motion_rate: float = typer.Option(60.0, "--motion-rate", help="Frame rate a named or file motion is made at (Hz)."),
    heading: float = typer.Option(0.0, "--heading", help="Rotation of the whole motion about vertical (deg, CCW)."),
    height: float = typer.Option(None, "--height", help="Body height of a named/file motion (m)."),
    acc_range: int = typer.Option(16, "--acc-range", help="Accelerometer full scale (±g): 2, 4, 8 or 16."),
    gyr_range: int = typer.Option(2000, "--gyr-range", help="Gyroscope full scale (±°/s): 250, 500, 1000 or 2000."),
    severity: float = typer.Option(1.0, "--severity", help="Scale of every random error (1 = datasheet-like)."),
    no_joint_truth: bool = typer.Option(
        False, "--no-joint-truth", help="Do not store the 24 joint rotations at every sample (smaller files)."
    ),
    calibration_out: Path = typer.Option(
        None,
        "--calibration-out",
        help="Also write the sensors' true calibration (S, mean b per triad) as a calibration JSON, "
        "e.g. for 'imocap fusion run --calibration' (a perfect ch. 3 calibration).",
    ),
) -> None:
    """Synthesize accelerometer, gyroscope and magnetometer signals of six body-worn sensors.

    The file holds t_ns, acc (m/s²), gyr (rad/s), mag (µT; NaN between magnetometer samples), the true
    sensor orientations (ENU) and every other ground truth (truth_* arrays, meta_json). See docs/simulation.md.
    """
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from imocap.core.sim import ErrorConfig, SynthError, synthesize_recording

    if seconds <= 0:
        raise CliError(f"--seconds must be positive, got {seconds}")
    if not 1.0 <= rate <= 10_000.0:
        raise CliError(f"--rate {rate} Hz is outside 1–10000 Hz (the thesis' systems run 60–1000 Hz)")
    if severity < 0:
        raise CliError(f"--severity must be ≥ 0, got {severity}")
    if out.suffix != ".npz":
        raise CliError(f"--out {out} must end in .npz (the recording format is npz)")
    cfg = ErrorConfig(severity=severity) if errors else False
    t_start = time.perf_counter()
    with Progress(
        TextColumn("synthesizing"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"), TimeElapsedColumn()
    ) as bar:
        task = bar.add_task("synth", total=1.0)
        try:
            rec = synthesize_recording(
                motion,
                seconds,
                rate,
                seed=seed,
                part=part,
                errors=cfg,
                environment=environment,
                height_m=height,
                mag_rate_hz=mag_rate,
                motion_rate_hz=motion_rate,
                heading_deg=heading,
                acc_range_g=acc_range,
                gyr_range_dps=gyr_range,
                joint_truth=not no_joint_truth,
                progress=lambda f: bar.update(task, completed=f),
            )
        except SynthError as e:
            raise CliError(str(e)) from e
    path = rec.save(out)
    if calibration_out is not None:
        import json

        calibration_out.write_text(json.dumps(rec.meta["truth_calibration"], indent=1))
        typer.echo(f"wrote {calibration_out}: true calibration of {len(rec.sensors)} sensors")
    elapsed = time.perf_counter() - t_start
    import numpy as np

    n_mag = int(np.count_nonzero(~np.isnan(rec.mag[:, 0, 0])))
    typer.echo(
        f"wrote {path}: {rec.n_samples} samples × {len(rec.sensors)} sensors at {rec.rate_hz:g} Hz "
        f"({n_mag} magnetometer samples), part {rec.meta['part']['name']}, environment {environment}, "
        f"errors {'on' if errors else 'off'}, in {elapsed:.1f} s"
    )


def register(app: typer.Typer) -> None:
    app.command("synth")(synth)
