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
    tls_cert: str = typer.Option(
        None, "--tls-cert", help="Router certificate (PEM) for tls/ endpoints; IMOCAP_TLS_CERT."
    ),
    tls_key: str = typer.Option(None, "--tls-key", help="Its private key (PEM); IMOCAP_TLS_KEY."),
    tls_ca: str = typer.Option(
        None, "--tls-ca", help="CA of the clients and linked routers: requires their certificates (mutual TLS)."
    ),
    refusal_log: bool = typer.Option(
        True,
        "--refusal-log/--no-refusal-log",
        help="Log each access-control refusal (ACCESS DENIED). It costs router CPU for every message while access "
        "control is on (docs/benchmarks.md, TLS cost); TLS refusals are logged either way.",
    ),
) -> None:
    """Run a router until Ctrl-C or SIGTERM. Services connect to it as clients (IMOCAP_ROUTER).

    With access control in its configuration (imocap acl), every refusal is logged as 'ACCESS DENIED'
    (docs/security.md)."""
    from imocap.bus.config import ConfigError, bus_config, load_document, router_defaults
    from imocap.bus.service import Service
    from imocap.bus.session import BusError
    from imocap.cli._proc import setup_logging

    setup_logging()
    refusals = _show_zenoh_log(refusal_log)
    env = {k: v for k, v in os.environ.items() if k not in ("IMOCAP_ROUTER", "IMOCAP_MODE")}
    try:
        doc = load_document(config, env)
        cfg = bus_config(
            doc,
            env,
            mode="router",
            listen=listen or None,
            router=connect or None,
            defaults=router_defaults(),
            tls={"ca": tls_ca, "cert": tls_cert, "key": tls_key},
        )
        svc = Service("router", bus=cfg, instance=instance)
        with svc:
            print(f"router: listening on {', '.join(cfg.listen)} (ready)", flush=True)
            svc.wait(seconds)
    except (ConfigError, BusError) as e:
        raise CliError(str(e)) from None
    finally:
        refusals.stop()


def _show_zenoh_log(refusals: bool):
    """zenoh's warnings (TLS and authentication failures say why only there) and, with ``refusals``, the
    access-control refusals, as clear lines (imocap.security.refusals); RUST_LOG, when set, is used as it is."""
    import zenoh

    from imocap.security.refusals import RefusalLog, log_directive

    reader = RefusalLog()
    reader.start()
    zenoh.init_log_from_env_or(log_directive("warn") if refusals else "warn")
    return reader


def register(app: typer.Typer) -> None:
    app.command("router")(router)
