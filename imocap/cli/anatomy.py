"""``imocap anatomy``: body-segment orientations and joint angles from sensor orientations (thesis ch. 5, §7.4.4).

``imocap anatomy run --input est.npz --recording rec.npz --output seg.npz`` calibrates the sensors to
their segments from the recording's I-pose (static, or with the functional movements), corrects drift
at neutral poses and writes the segment file (docs/formats.md) on a common grid of hub time. With a
synthetic recording (``truth_q_world_from_segment``) it prints the error against the truth. The live
service (``imocap anatomy serve``) joins this same sub-app.
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

from imocap.cli.errors import CliError

anatomy_app = typer.Typer(
    help="Anatomy: sensor-to-segment calibration, drift correction, segments and joint angles (thesis ch. 5).",
    no_args_is_help=True,
)


def _window(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        a, b = (float(x) for x in text.split(":"))
    except ValueError:
        raise CliError(f"--calibration-window {text!r}: write START:END in seconds, e.g. 0.5:2.5") from None
    if not b > a >= 0:
        raise CliError(f"--calibration-window {text!r}: END must be after START and START ≥ 0")
    return a, b


@anatomy_app.command("run")
def run(
    input: Path = typer.Option(..., "--input", "-i", help="Fusion result (npz from 'imocap fusion run')."),
    recording: Path = typer.Option(
        None, "--recording", "-r", help="The recording (npz): accelerometer for drift detection, truth if synthetic."
    ),
    output: Path = typer.Option(..., "--output", "-o", help="Segment file to write (npz, docs/formats.md)."),
    rate: float = typer.Option(60.0, "--rate", help="Output grid rate (Hz, 30–120)."),
    method: str = typer.Option("static", "--method", help="static (I-pose) or functional (I-pose + movements)."),
    calibration_window: str = typer.Option(
        None, "--calibration-window", help="I-pose START:END in s from the first sample (default: first still ≥ 1 s)."
    ),
    windows: Path = typer.Option(
        None, "--windows", help="functional: JSON {name: [start_s, end_s]} for i_pose and each movement."
    ),
    no_drift: bool = typer.Option(False, "--no-drift", help="Keep the calibrated offsets (no drift correction)."),
    convention: str = typer.Option("ISB", "--convention", help="Joint angles: ISB or XYZ (thesis Fig. 5.5)."),
) -> None:
    """Calibrate, convert every sample to segment orientations on the grid, write the segment file."""
    import numpy as np

    from imocap.core.anatomy.calibration import CalibrationRejected
    from imocap.core.anatomy.drift import DriftParams
    from imocap.core.anatomy.offline import run_anatomy, segment_errors_deg
    from imocap.core.anatomy.segment_file import save_segments
    from imocap.core.recording import Recording, RecordingError

    if method not in ("static", "functional"):
        raise CliError(f"--method {method!r}: choose static or functional")
    if not 30.0 <= rate <= 120.0:
        raise CliError(f"--rate {rate}: choose 30–120 Hz")
    if convention not in ("ISB", "XYZ"):
        raise CliError(f"--convention {convention!r}: choose ISB or XYZ")
    if output.suffix != ".npz":
        raise CliError(f"--output {output} must end in .npz")
    if not input.exists():
        raise CliError(f"--input {input}: no such file")
    try:
        with np.load(input, allow_pickle=False) as d:
            est = {k: d[k] for k in d.files}
    except Exception as e:  # noqa: BLE001 - any unreadable file gets the same message
        raise CliError(f"--input {input} is not a readable npz file ({e})") from e
    for k in ("t_ns", "sensors", "q_world_from_sensor"):
        if k not in est:
            raise CliError(f"--input {input} lacks '{k}': give the output of 'imocap fusion run'")
    rec = None
    if recording is not None:
        try:
            rec = Recording.load(recording)
        except RecordingError as e:
            raise CliError(str(e)) from e
        if rec.n_samples != len(est["t_ns"]) or not np.array_equal(rec.t_ns, est["t_ns"]):
            raise CliError(f"--recording {recording} has other time stamps than --input {input}: give the pair")
    win_s = None
    if windows is not None:
        try:
            win_s = {k: (float(v[0]), float(v[1])) for k, v in json.loads(windows.read_text()).items()}
        except (OSError, ValueError, TypeError, IndexError) as e:
            raise CliError(f"--windows {windows}: must be a JSON object {{name: [start_s, end_s]}} ({e})") from e
    elif method == "functional":
        raise CliError("--method functional needs --windows (i_pose and the movements, in seconds)")
    sensors = [str(s) for s in est["sensors"]]
    try:
        res = run_anatomy(
            est["t_ns"],
            sensors,
            est["q_world_from_sensor"],
            est.get("cov"),
            acc=est.get("acc") if rec is None else rec.acc,  # an MVNX import carries its own
            rate_hz=rate,
            method=method,
            window_s=_window(calibration_window),
            windows_s=win_s,
            drift_params=DriftParams(enabled=not no_drift),
            convention=convention,
        )
    except CalibrationRejected as e:
        raise CliError(f"calibration rejected: {e}") from e
    except ValueError as e:
        raise CliError(str(e)) from e
    save_segments(output, res.block, rate, res.calibration, res.joints)
    t0 = int(est["t_ns"][0])
    a, b = res.window
    n_drift = sum(1 for e in res.block.events if e.get("kind") == "drift_correction")
    typer.echo(
        f"wrote {output}: {res.block.n_frames} frames × {len(res.block.segments)} segments at {rate:g} Hz, "
        f"{len(res.joints.joints)} joints; {method} calibration on {(est['t_ns'][a] - t0) * 1e-9:.2f}–"
        f"{(est['t_ns'][b - 1] - t0) * 1e-9:.2f} s, heading {res.calibration.quality.get('heading_deg', 0):.1f}°; "
        f"{n_drift} drift corrections; stale {100 * res.block.stale.mean():.2f} % of segment frames"
    )
    if rec is not None and "truth_q_world_from_segment" in rec.extras:
        err = segment_errors_deg(res.block, rec.t_ns, rec.extras["truth_q_world_from_segment"], int(est["t_ns"][b - 1]))
        typer.echo("segment error against truth after the calibration (deg):  median / RMS world  |  root-relative")
        for k, seg in enumerate(res.block.segments):
            w, r = err["world"][k], err["root_relative"][k]
            typer.echo(f"  {res.block.sensors[k]:>16} ({seg}): {w[0]:6.2f} / {w[1]:6.2f}  |  {r[0]:6.2f} / {r[1]:6.2f}")


def register(app: typer.Typer) -> None:
    app.add_typer(anatomy_app, name="anatomy")
