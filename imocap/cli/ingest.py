"""``imocap ingest``: hub bytes from a serial port (or socket, pty, BLE) → raw samples on the bus."""

from __future__ import annotations

import typer

from imocap.cli.errors import CliError


def _services():
    """Import the service adapter (the ``services`` package, installed beside ``imocap``)."""
    import services.ingest.service as mod

    return mod


def ingest(
    port: str = typer.Option(
        None, "--port", "-p", help="pyserial URL: /dev/ttyUSB0, socket://host:port, rfc2217://…, a pty."
    ),
    config: str = typer.Option(None, "--config", "-c", help="json5 file with 'bus' and 'ingest' sections."),
    subject: str = typer.Option(None, "--subject", help="Default subject '<site>/<person>' of the nodes."),
    nodes: str = typer.Option(
        None, "--nodes", help="Node map, e.g. '1=left_wrist,2=right_wrist' (default: six sites)."
    ),
    calibration: str = typer.Option(None, "--calibration", help="Triad calibration JSON by sensor name."),
    part: str = typer.Option(None, "--part", help="Default part model: icm20602_mmc3416 or mpu9150."),
    router: str = typer.Option(None, "--router", help="Router endpoint (default IMOCAP_ROUTER or tcp/127.0.0.1:7447)."),
    instance: str = typer.Option(None, "--instance", help="Instance name (default IMOCAP_INSTANCE or host-pid)."),
    seconds: float = typer.Option(None, "--seconds", help="Stop after this long (default: until Ctrl-C / SIGTERM)."),
    verbose: bool = typer.Option(False, "--verbose", "-v"),
) -> None:
    """Read hub frames and publish each sensor's samples on mocap/<site>/<person>/imu/<sensor>/raw."""
    from imocap.bus.config import ConfigError, bus_config, config_path, read_file
    from imocap.bus.session import BusError, Stopped
    from imocap.cli._proc import setup_logging

    setup_logging(verbose)
    svc_mod = _services()
    from services.ingest.config import load_ingest_config

    try:
        path = config_path(config)
        doc = read_file(path)
        bus = bus_config(doc, router=router)
        cfg = load_ingest_config(
            doc, port=port, subject=subject, nodes=nodes, calibration=calibration, part=part, source_file=path
        )
        svc_mod.Ingest(cfg, bus, instance=instance).run(seconds)
    except (ConfigError, BusError) as e:
        raise CliError(str(e).removeprefix("ingest: ")) from None
    except Stopped:
        return


def register(app: typer.Typer) -> None:
    app.command("ingest")(ingest)
