"""Bus configuration: a json5 file, then environment, then command-line flags (later wins).

File (json5; every section optional, services read their own section beside ``bus``)::

    {
      bus: {
        mode: "client",                        // "client" (services), "router" (imocap router), "peer"
        connect: ["tcp/127.0.0.1:7447"],       // router endpoints (alias: router: "tcp/...")
        listen: [],                            // endpoints to listen on (routers)
        multicast_scouting: false,
        open_timeout_s: null,                  // give up opening after this long; null: keep retrying
        tls: {ca: "ca.pem", cert: "client.pem", key: "client.key"},  // TLS / mutual TLS (docs/security.md)
        zenoh: {"transport/link/tx/lease": 2000},  // any other zenoh setting, by insert_json5 path
      },
      ingest: { ... },
    }

Environment: ``IMOCAP_CONFIG`` (the file), ``IMOCAP_ROUTER`` (comma-separated connect endpoints),
``IMOCAP_LISTEN``, ``IMOCAP_MODE``, ``IMOCAP_INSTANCE`` (a service's instance name), ``IMOCAP_TLS_CA``,
``IMOCAP_TLS_CERT``, ``IMOCAP_TLS_KEY`` (the TLS files).
A service's own section is layered the same way by :class:`imocap.bus.layered.Layered`.
"""

from __future__ import annotations

import json
import os
import re
import socket
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from imocap.security.tls import TlsFiles

DEFAULT_ROUTER = "tcp/127.0.0.1:7447"
MODES = ("client", "peer", "router")
_ENDPOINT = re.compile(r"^(tcp|tls|udp|quic|ws|unixsock-stream|unixpipe|serial|vsock)/\S+$")


class ConfigError(ValueError):
    """The configuration is wrong; the message says where and what to write instead."""


@dataclass(frozen=True)
class BusConfig:
    """How a process joins the bus."""

    mode: str = "client"
    connect: tuple[str, ...] = (DEFAULT_ROUTER,)
    listen: tuple[str, ...] = ()
    multicast_scouting: bool = False
    open_timeout_s: float | None = None  # None: retry opening until stopped
    retry_initial_s: float = 0.2  # first wait between open attempts (then doubled)
    retry_max_s: float = 2.0  # longest wait between open attempts
    zenoh: Mapping[str, Any] = field(default_factory=dict)  # extra settings by insert_json5 path
    tls: TlsFiles | None = None  # TLS / mutual TLS files (imocap.security.tls)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ConfigError(f"bus.mode is {self.mode!r}; use one of {', '.join(MODES)}")
        for what, eps in (("bus.connect", self.connect), ("bus.listen", self.listen)):
            for ep in eps:
                if not isinstance(ep, str) or not _ENDPOINT.match(ep):
                    raise ConfigError(
                        f"{what} endpoint {ep!r} is not a zenoh endpoint; write it as PROTOCOL/ADDRESS:PORT, "
                        f"e.g. {DEFAULT_ROUTER}"
                    )
        if self.mode == "client" and not self.connect:
            raise ConfigError(
                f"bus.connect is empty: a client needs a router endpoint (IMOCAP_ROUTER={DEFAULT_ROUTER}, "
                "or start one with 'imocap router')"
            )

    def to_zenoh(self):
        """The zenoh.Config for this configuration."""
        import zenoh

        c = zenoh.Config()
        _insert(c, "mode", self.mode)
        _insert(c, "scouting/multicast/enabled", self.multicast_scouting)
        _insert(c, "connect/endpoints", list(self.connect))
        _insert(c, "listen/endpoints", list(self.listen))
        # Short reconnect back-off after a router restart (default grows to 4 s).
        _insert(c, "connect/retry", {"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2.0})
        if self.mode == "router":
            _insert(c, "scouting/delay", 0)  # router open in ~3 ms instead of 500 ms (docs/bus-notes.md §1)
        for path, value in (self.tls.zenoh_settings(self.mode) if self.tls else {}).items():
            _insert(c, path, value)
        for path, value in self.zenoh.items():
            _insert(c, path, value)
        return c


def _insert(c, path: str, value: Any) -> None:
    try:
        c.insert_json5(path, json.dumps(value))
    except Exception as e:  # zenoh.ZError
        raise ConfigError(
            f"zenoh setting {path!r} = {value!r} was refused ({e}); set a whole section instead, "
            'e.g. "gateway": {...} rather than "gateway/south"'
        ) from e


def read_file(path: str | Path | None) -> dict:
    """The whole configuration document of a json5 file ({} for None)."""
    if path is None:
        return {}
    import json5

    p = Path(path)
    try:
        text = p.read_text()
    except FileNotFoundError:
        raise ConfigError(f"no configuration file at {p}; check --config or IMOCAP_CONFIG") from None
    except OSError as e:
        raise ConfigError(f"cannot read configuration file {p} ({e})") from None
    try:
        doc = json5.loads(text)
    except ValueError as e:
        raise ConfigError(f"{p} is not valid json5 ({e})") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{p} must hold one object {{...}} at the top")
    return doc


def config_path(path: str | Path | None = None, env: Mapping[str, str] | None = None) -> str | Path | None:
    """The configuration file: ``path`` (a --config flag), else ``IMOCAP_CONFIG``, else None."""
    env = os.environ if env is None else env
    return path or env.get("IMOCAP_CONFIG") or None


def load_document(path: str | Path | None = None, env: Mapping[str, str] | None = None) -> dict:
    """Read the file given by ``path`` or ``IMOCAP_CONFIG`` (an empty document when neither is set)."""
    return read_file(config_path(path, env))


def _split(value: str) -> tuple[str, ...]:
    return tuple(v.strip() for v in value.split(",") if v.strip())


def bus_config(
    doc: Mapping[str, Any] | None = None,
    env: Mapping[str, str] | None = None,
    *,
    mode: str | None = None,
    router: str | list[str] | None = None,
    listen: str | list[str] | None = None,
    defaults: BusConfig | None = None,
    tls: Mapping[str, str | None] | None = None,
) -> BusConfig:
    """Merge file (``doc['bus']``), environment and flags (the keyword arguments) into a BusConfig.
    ``tls``: flags ``{ca, cert, key}`` (None values are not given)."""
    env = os.environ if env is None else env
    cfg = defaults or BusConfig()
    section = dict((doc or {}).get("bus") or {})
    known = {"mode", "connect", "router", "listen", "multicast_scouting", "open_timeout_s", "zenoh", "tls"}
    unknown = set(section) - known
    if unknown:
        raise ConfigError(f"bus section has unknown setting(s) {sorted(unknown)}; known: {', '.join(sorted(known))}")
    changes: dict[str, Any] = {}
    if "mode" in section:
        changes["mode"] = section["mode"]
    for k in ("connect", "router"):
        if k in section:
            v = section[k]
            changes["connect"] = (v,) if isinstance(v, str) else tuple(v)
    if "listen" in section:
        v = section["listen"]
        changes["listen"] = (v,) if isinstance(v, str) else tuple(v)
    if "multicast_scouting" in section:
        changes["multicast_scouting"] = bool(section["multicast_scouting"])
    if "open_timeout_s" in section:
        changes["open_timeout_s"] = section["open_timeout_s"]
    if "zenoh" in section:
        if not isinstance(section["zenoh"], dict):
            raise ConfigError('bus.zenoh must be an object of zenoh settings, e.g. {"transport/link/tx/lease": 2000}')
        changes["zenoh"] = dict(section["zenoh"])
    tls = _tls_files(section.get("tls"), env, tls)
    if tls != cfg.tls:
        changes["tls"] = tls
    # environment
    if env.get("IMOCAP_MODE"):
        changes["mode"] = env["IMOCAP_MODE"]
    if env.get("IMOCAP_ROUTER"):
        changes["connect"] = _split(env["IMOCAP_ROUTER"])
    if env.get("IMOCAP_LISTEN"):
        changes["listen"] = _split(env["IMOCAP_LISTEN"])
    # flags
    if mode:
        changes["mode"] = mode
    if router:
        changes["connect"] = _split(router) if isinstance(router, str) else tuple(router)
    if listen:
        changes["listen"] = _split(listen) if isinstance(listen, str) else tuple(listen)
    return replace(cfg, **changes)


def _tls_files(section: Any, env: Mapping[str, str], flags: Mapping[str, str | None] | None) -> TlsFiles | None:
    """bus.tls of the file, then IMOCAP_TLS_{CA,CERT,KEY}, then the flags; None when none is set."""
    if section is not None and not isinstance(section, dict):
        raise ConfigError('bus.tls must be an object, e.g. {ca: "ca.pem", cert: "client.pem", key: "client.key"}')
    files = dict(section or {})
    for k in ("ca", "cert", "key"):
        if env.get(f"IMOCAP_TLS_{k.upper()}"):
            files[k] = env[f"IMOCAP_TLS_{k.upper()}"]
        if (flags or {}).get(k):
            files[k] = flags[k]
    if not any(files.values()):
        return None
    try:
        return TlsFiles.from_mapping(files)
    except ValueError as e:
        raise ConfigError(str(e)) from None


def router_defaults() -> BusConfig:
    """Defaults of ``imocap router``: router mode, listening on the default endpoint, connecting nowhere."""
    return BusConfig(mode="router", connect=(), listen=(DEFAULT_ROUTER,))


def instance_name(env: Mapping[str, str] | None = None, given: str | None = None) -> str:
    """A service instance name: the flag, else IMOCAP_INSTANCE, else '<hostname>-<pid>'."""
    env = os.environ if env is None else env
    name = given or env.get("IMOCAP_INSTANCE") or f"{socket.gethostname()}-{os.getpid()}"
    return re.sub(r"[^A-Za-z0-9_.\-]", "-", name)[:64]
