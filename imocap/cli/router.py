"""``imocap router``: a Zenoh router in a Python process, for the demo, the tests and a small edge box."""

from __future__ import annotations

import os

import typer

from imocap.cli.errors import CliError


def router(
    listen: list[str] = typer.Option(
        None, "--listen", "-l", help="Endpoint to listen on (repeat); default tcp/127.0.0.1:7447."
    ),
    connect: list[str] = typer.Option(
        None, "--connect", help="Another router to link to (router-to-router), repeatable."
    ),
    config: str = typer.Option(None, "--config", "-c", help="json5 file with a 'bus' section (deploy/router-*.json5)."),
    instance: str = typer.Option(None, "--instance", help="Instance name on imocap/alive/router/<instance>."),
    seconds: float = typer.Option(None, "--seconds", help="Stop after this long (default: until Ctrl-C / SIGTERM)."),
) -> None:
    """Run a router until Ctrl-C or SIGTERM. Services connect to it as clients (IMOCAP_ROUTER)."""
    from imocap.bus.config import ConfigError, bus_config, load_document, router_defaults
    from imocap.bus.service import Service
    from imocap.bus.session import BusError
    from imocap.cli._proc import setup_logging

    setup_logging()
    env = {k: v for k, v in os.environ.items() if k not in ("IMOCAP_ROUTER", "IMOCAP_MODE")}
    try:
        doc = load_document(config, env)
        cfg = bus_config(
            doc, env, mode="router", listen=listen or None, router=connect or None, defaults=router_defaults()
        )
        svc = Service("router", bus=cfg, instance=instance)
        with svc:
            print(f"router: listening on {', '.join(cfg.listen)} (ready)", flush=True)
            svc.wait(seconds)
    except (ConfigError, BusError) as e:
        raise CliError(str(e)) from None


def register(app: typer.Typer) -> None:
    app.command("router")(router)
