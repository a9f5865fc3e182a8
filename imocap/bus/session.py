"""Open a Zenoh session from a BusConfig, retrying while the router is not up yet.

A client cannot open without a router: ``zenoh.open`` raises within 10 ms (docs/bus-notes.md §1). So
services retry with a doubling back-off (0.2 s → 2 s by default) and say once, clearly, what
they are waiting for. After the session is open, zenoh itself reconnects to a restarted router.
"""

from __future__ import annotations

import logging
import threading
import time

from imocap.bus.config import BusConfig

log = logging.getLogger("imocap.bus")

_log_init = False


class BusError(RuntimeError):
    """The bus could not be joined; the message says what to check."""


class Stopped(Exception):
    """A stop was requested (SIGTERM/SIGINT) while waiting."""


def _init_zenoh_log() -> None:
    global _log_init
    if not _log_init:
        import zenoh

        zenoh.try_init_log_from_env()  # RUST_LOG=warn shows TLS/auth causes (docs/bus-notes.md §6)
        _log_init = True


def open_session(cfg: BusConfig, *, stop: threading.Event | None = None, who: str = "imocap"):
    """A zenoh.Session for ``cfg``. Clients retry until ``cfg.open_timeout_s`` (forever when None)
    or until ``stop`` is set (then :class:`Stopped`). Raises :class:`BusError` on failure."""
    import zenoh

    _init_zenoh_log()
    if cfg.tls is not None and cfg.tls.missing():
        raise BusError(
            f"{who}: bus.tls names no file at {', '.join(cfg.tls.missing())}; make development certificates with "
            "'imocap certs' (docs/security.md) or point bus.tls / IMOCAP_TLS_* at yours"
        )
    eps = ", ".join(cfg.connect) or "(none)"
    delay = cfg.retry_initial_s
    t0 = time.monotonic()
    attempts = 0
    while True:
        try:
            session = zenoh.open(cfg.to_zenoh())
            if attempts:
                log.info("%s: connected to the router at %s after %.1f s", who, eps, time.monotonic() - t0)
            return session
        except zenoh.ZError as e:
            if cfg.mode != "client":
                raise BusError(f"{who}: cannot open a {cfg.mode} session (listen {list(cfg.listen)}): {e}") from e
            attempts += 1
            elapsed = time.monotonic() - t0
            if cfg.open_timeout_s is not None and elapsed + delay > cfg.open_timeout_s:
                raise BusError(
                    f"{who}: no router answered at {eps} within {cfg.open_timeout_s:g} s; start one with "
                    f"'imocap router' or point IMOCAP_ROUTER / --router at a running one (last error: {_short(e)})"
                    f"{_tls_hint(cfg)}"
                ) from e
            if attempts == 1:
                log.warning(
                    "%s: no router at %s yet (%s); retrying with back-off up to %.1f s. Start one with "
                    "'imocap router', or set IMOCAP_ROUTER / --router.%s",
                    who,
                    eps,
                    _short(e),
                    cfg.retry_max_s,
                    _tls_hint(cfg),
                )
            elif attempts % 10 == 0:
                log.warning("%s: still no router at %s after %.0f s; retrying", who, eps, elapsed)
            if stop is not None:
                if stop.wait(delay):
                    raise Stopped() from None
            else:
                time.sleep(delay)
            delay = min(delay * 2, cfg.retry_max_s)


def _tls_hint(cfg: BusConfig) -> str:
    """Why a TLS open may fail: zenoh says only 'Unable to connect' (docs/bus-notes.md §6)."""
    if not any(ep.startswith("tls/") for ep in cfg.connect):
        return ""
    return (
        " A TLS endpoint fails the same way when the router refuses this member's certificate (none, or one of "
        "another CA) or this member does not trust the router's (bus.tls.ca); the router's log says which, and "
        "RUST_LOG=warn prints it here (docs/security.md)."
    )


def _short(e: Exception) -> str:
    text = str(e)
    return text.split(" at /")[0].strip()
