"""Settings of ``imocap dashboard``: where it listens, how much it keeps, and whether that address is safe.

Loopback only by default. Bound to any other address it serves every subject on the bus to whoever reaches
the port, so it says so with a warning; access rules per viewer come from the deployment's authoriser
(``app.make_app(authorize=...)``, the hook for the security issue's credentials), not from this file.
"""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass

DEFAULT_LISTEN = "127.0.0.1:8770"


class DashboardConfigError(ValueError):
    """A setting that cannot be used; the message says what to write instead."""


@dataclass(frozen=True)
class DashboardConfig:
    """host, port: where the HTTP/WebSocket server listens; queue_len: messages kept per browser before the
    oldest are dropped; keep_s: seconds of poses kept per subject (curves' backlog, exercise view);
    live_after_s: a subject or service silent longer than this is shown as down."""

    host: str = "127.0.0.1"
    port: int = 8770
    queue_len: int = 240
    keep_s: float = 120.0
    live_after_s: float = 2.0
    angles_hz: float = 5.0
    history_max_frames: int = 1800

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"


def parse_listen(text: str) -> tuple[str, int]:
    """'HOST:PORT' (IPv6 as '[::1]:PORT') → (host, port); DashboardConfigError with an example otherwise."""
    host, sep, port = text.strip().rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise DashboardConfigError(f"--listen {text!r}: write HOST:PORT, e.g. 127.0.0.1:8770 or [::1]:8770")
    return host, int(port)


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and 'localhost'."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def exposure_warning(host: str) -> str | None:
    """The warning to print when ``host`` is not loopback (None when it is)."""
    if is_loopback(host):
        return None
    return (
        f"dashboard: WARNING: listening on {host}, not loopback: anyone who reaches this port sees every subject "
        "on the bus and can drive calibrations. Put it behind the deployment's access control (docs/dashboard.md)."
    )
