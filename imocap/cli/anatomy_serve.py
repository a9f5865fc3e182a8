"""``imocap anatomy serve`` and ``imocap anatomy calibrate``: the live anatomy service and its guided calibration.

Attaches both commands to the ``imocap anatomy`` group of :mod:`imocap.cli.anatomy` (which holds the
offline ``run``); listed after ``anatomy`` in SUBCOMMANDS so the group exists first.
"""

from __future__ import annotations

import json

import typer

from imocap.cli.errors import CliError


def serve(
    shard: str = typer.Option(None, "--shard", help="Replica i of n, 'i/n' (default 0/1: every subject)."),
    subjects: str = typer.Option(
        None, "--subjects", help="Subjects to subscribe, comma-separated '<site>/<person>' patterns (default '*/*')."
    ),
    rate_hz: float = typer.Option(None, "--rate-hz", help="Segment frame rate, Hz (default 60; 15–240)."),
    state_dir: str = typer.Option(
        None,
        "--state-dir",
        help="Folder of accepted calibrations (default ~/.local/state/imocap/anatomy; 'none': keep none).",
    ),
    auto_calibrate: bool = typer.Option(
        None,
        "--auto-calibrate/--no-auto-calibrate",
        help="Calibrate a subject with no stored calibration from its first still I-pose (default on).",
    ),
    still_s: float = typer.Option(None, "--still-s", help="Length of the still I-pose window, s (default 1.5)."),
    config: str = typer.Option(None, "--config", "-c", help="json5 file with 'bus' and 'anatomy' sections."),
    router: str = typer.Option(None, "--router", help="Router endpoint (default IMOCAP_ROUTER or tcp/127.0.0.1:7447)."),
    instance: str = typer.Option(None, "--instance", help="Instance name (default IMOCAP_INSTANCE or host-pid)."),
    seconds: float = typer.Option(None, "--seconds", help="Stop after this long (default: until Ctrl-C / SIGTERM)."),
    verbose: bool = typer.Option(False, "--verbose", "-v"),
) -> None:
    """Sensor orientations → body segments: mocap/<subject>/imu/*/orientation → .../segments (60 Hz).

    Each subject is calibrated first: restored from its stored calibration, guided over the bus
    ('imocap anatomy calibrate'), or automatically from its first still I-pose. Replicas split the
    subjects by a stable hash (--shard 0/2, --shard 1/2).
    """
    from imocap.bus.config import ConfigError, bus_config, config_path, read_file
    from imocap.bus.session import BusError, Stopped
    from imocap.cli._proc import setup_logging
    from services.anatomy.config import load_anatomy_config
    from services.anatomy.service import Anatomy

    setup_logging(verbose)
    try:
        path = config_path(config)
        doc = read_file(path)
        bus = bus_config(doc, router=router)
        cfg = load_anatomy_config(
            doc,
            shard=shard,
            subjects=subjects,
            rate_hz=rate_hz,
            state_dir=state_dir,
            auto_calibrate=auto_calibrate,
            still_s=still_s,
            source_file=path,
        )
        Anatomy(cfg, bus, instance=instance).run(seconds)
    except (ConfigError, BusError) as e:
        raise CliError(str(e).removeprefix("anatomy: ")) from None
    except Stopped:
        return


def calibrate(
    subject: str = typer.Argument(..., help="Subject '<site>/<person>', e.g. demo/s01."),
    action: str = typer.Argument("status", help="start, capture, status, accept or cancel."),
    router: str = typer.Option(None, "--router", help="Router endpoint (default IMOCAP_ROUTER or tcp/127.0.0.1:7447)."),
    timeout: float = typer.Option(5.0, "--timeout", help="Wait this long for the anatomy service's answer, s."),
) -> None:
    """One step of a subject's guided calibration, answered by the anatomy service that owns the subject.

    Typical session: 'start' (the subject stands still in the I-pose: upright, arms straight down),
    'capture' (repeat until it says captured; a refusal says why), then 'accept'.
    """
    import zenoh

    from imocap.bus import keys
    from imocap.bus.config import ConfigError, bus_config
    from imocap.bus.session import BusError, open_session
    from services.anatomy.guided import ACTIONS

    if action not in ACTIONS:
        raise CliError(f"unknown action '{action}'; choose one of {', '.join(ACTIONS)}")
    try:
        keys.validate_subject(subject)
        session = open_session(bus_config({}, router=router), who="anatomy-calibrate")
    except (keys.BadKey, ConfigError, BusError) as e:
        raise CliError(str(e)) from None
    try:
        replies = session.get(
            f"{keys.anatomy_calibrate(subject)}?action={action}", timeout=timeout, target=zenoh.QueryTarget.ALL
        )
        answers = [json.loads(r.ok.payload.to_bytes()) for r in replies if r.ok is not None]
    finally:
        session.close()
    if not answers:
        raise CliError(f"no anatomy service answered for {subject} within {timeout:g} s; is 'imocap anatomy serve' up?")
    for a in answers:
        typer.echo(json.dumps(a, indent=1))
        if "error" in a:
            raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    from imocap.cli.anatomy import anatomy_app

    anatomy_app.command("serve")(serve)
    anatomy_app.command("calibrate")(calibrate)
