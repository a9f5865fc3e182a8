"""``imocap dashboard``: the remote dashboard in the browser (services/dashboard, docs/dashboard.md)."""

from __future__ import annotations

import typer

from imocap.cli.errors import CliError
from services.dashboard.config import DEFAULT_LISTEN


def dashboard(
    listen: str = typer.Option(
        DEFAULT_LISTEN,
        "--listen",
        help="HOST:PORT to listen on (loopback by default; a warning otherwise).",
    ),
    router: str = typer.Option(None, "--router", help="Router endpoint (default IMOCAP_ROUTER or tcp/127.0.0.1:7447)."),
    config: str = typer.Option(
        None, "--config", help="json5 file whose 'bus' section is used (TLS, credentials); default IMOCAP_CONFIG."
    ),
    seconds: float = typer.Option(None, "--seconds", help="Stop after this long (default: until Ctrl-C / SIGTERM)."),
    queue: int = typer.Option(240, "--queue", help="Messages kept per browser; a slower browser loses the oldest."),
    verbose: bool = typer.Option(False, "--verbose", "-v"),
) -> None:
    """Serve the dashboard: live 3D body with σ, joint-angle curves, guided calibration, history, exercise view.

    Open the printed URL in a browser. The page lists the subjects and services on the bus (liveliness and
    status), drives the anatomy service's guided calibration and reads recorded sessions from the store's history.
    It only watches: a slow browser loses frames on its side and the bus is unaffected.
    """
    from imocap.bus.config import ConfigError, bus_config, load_document
    from imocap.cli._proc import setup_logging
    from services.dashboard.config import DashboardConfig, DashboardConfigError, parse_listen
    from services.dashboard.serve import run

    setup_logging(verbose)
    try:
        host, port = parse_listen(listen)
        if queue < 1:
            raise DashboardConfigError(f"--queue {queue}: must be at least 1")
        bus = bus_config(load_document(config), router=router)
        status = run(DashboardConfig(host=host, port=port, queue_len=queue), bus, seconds)
    except (ConfigError, DashboardConfigError) as e:
        raise CliError(str(e)) from None
    if status:
        raise typer.Exit(status)


def register(app: typer.Typer) -> None:
    app.command("dashboard")(dashboard)
