"""Run the dashboard: bind the listening socket (a clear error when taken), start uvicorn, stop on SIGTERM/SIGINT
or after ``seconds``. The ready line is ``dashboard: serving http://HOST:PORT/``."""

from __future__ import annotations

import logging
import signal
import socket
import threading

from imocap.bus.config import BusConfig
from services.dashboard.app import make_app
from services.dashboard.bridge import Bridge
from services.dashboard.config import DashboardConfig, DashboardConfigError, exposure_warning

log = logging.getLogger("imocap.dashboard")


def bind(cfg: DashboardConfig) -> socket.socket:
    """The listening socket; DashboardConfigError that names the address when it cannot be had."""
    family = socket.AF_INET6 if ":" in cfg.host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((cfg.host, cfg.port))
    except OSError as e:
        sock.close()
        raise DashboardConfigError(
            f"cannot listen on {cfg.host}:{cfg.port} ({e.strerror}); choose another with --listen HOST:PORT"
        ) from None
    sock.listen(128)
    return sock


def run(cfg: DashboardConfig, bus: BusConfig, seconds: float | None = None, authorize=None) -> int:
    """Serve until stopped. Returns the exit status."""
    import uvicorn

    warning = exposure_warning(cfg.host)
    if warning:
        print(warning, flush=True)
    sock = bind(cfg)
    extra = {} if authorize is None else {"authorize": authorize}
    app = make_app(cfg, lambda state, fanout: Bridge(bus, state, fanout), **extra)
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", ws="websockets-sansio", lifespan="on"))
    if seconds is not None:
        threading.Timer(seconds, lambda: setattr(server, "should_exit", True)).start()
    started = threading.Thread(target=_say_when_started, args=(server, cfg), daemon=True)
    started.start()
    # uvicorn shuts down gracefully on SIGTERM/SIGINT, then raises the signal again for the handler it found:
    # ours notes it, so that a stop asked for is a clean exit (status 0) and says so
    asked: list[int] = []
    old = {s: signal.signal(s, lambda sig, _f: asked.append(sig)) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        server.run(sockets=[sock])
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    print("dashboard: stopped" + (f" ({signal.Signals(asked[0]).name})" if asked else ""), flush=True)
    return 0


def _say_when_started(server, cfg: DashboardConfig) -> None:
    import time

    while not server.started and not server.should_exit:
        time.sleep(0.05)
    if server.started:
        print(f"dashboard: serving {cfg.url} (open it in a browser)", flush=True)
