"""TLS files of a bus member and the zenoh settings they become (docs/security.md).

A client with ``ca`` only checks the router's certificate (TLS); with ``cert`` and ``key`` too it also proves
who it is (mutual TLS, the common name being its identity for access control). A router with ``cert`` and
``key`` listens on ``tls/...`` endpoints; with ``ca`` too it requires client certificates from that CA, and it
presents the same certificate when it links to another router.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

_TLS = "transport/link/tls/"


@dataclass(frozen=True)
class TlsFiles:
    """PEM files: the CA that signs the other side (``ca``), this member's certificate and private key."""

    ca: str | None = None
    cert: str | None = None
    key: str | None = None

    def __post_init__(self) -> None:
        if (self.cert is None) != (self.key is None):
            raise ValueError("TLS needs both a certificate and its private key (bus.tls.cert and bus.tls.key)")

    @classmethod
    def from_mapping(cls, m: Mapping[str, str], base: Path | None = None) -> TlsFiles:
        """From ``{ca, cert, key}``; relative paths are taken from ``base`` (the configuration file's folder)."""
        unknown = set(m) - {"ca", "cert", "key"}
        if unknown:
            raise ValueError(f"bus.tls has unknown setting(s) {sorted(unknown)}; known: ca, cert, key")
        return cls(**{k: _resolve(v, base) for k, v in m.items() if v})

    def missing(self) -> list[str]:
        """The files named here that do not exist."""
        return [p for p in (self.ca, self.cert, self.key) if p and not Path(p).is_file()]

    def zenoh_settings(self, mode: str) -> dict[str, object]:
        """Zenoh settings by insert_json5 path for a member in ``mode`` ("client", "peer", "router")."""
        s: dict[str, object] = {}
        if self.ca:
            s[_TLS + "root_ca_certificate"] = self.ca
        if self.cert:
            s[_TLS + "connect_certificate"] = self.cert
            s[_TLS + "connect_private_key"] = self.key
            if mode != "client":
                s[_TLS + "listen_certificate"] = self.cert
                s[_TLS + "listen_private_key"] = self.key
        # a client sends its certificate only with enable_mtls (docs/bus-notes.md §6); a router then asks for one
        if self.cert and (self.ca or mode == "client"):
            s[_TLS + "enable_mtls"] = True
        return s


def _resolve(path: str, base: Path | None) -> str:
    p = Path(path).expanduser()
    return str(p if p.is_absolute() or base is None else (base / p))
