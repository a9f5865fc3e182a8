"""A secured deployment for the tests: certificates from ``imocap certs``, configurations from ``imocap acl``,
real ``imocap router`` processes on loopback and client sessions of the test process."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

from imocap.security import acl, certs

ROUTERS = ("siteA", "siteB", "cloud")
CLIENTS = ("ingest-siteA", "ingest-siteB", "fusion-siteA", "dash-siteA", "dash-siteB", "store", "stranger")


def make_pki(root: Path, ca_name: str = "imocap-test-ca", routers=ROUTERS, clients=CLIENTS) -> Path:
    """A CA with router and client certificates under ``root`` (``stranger`` is in no rules file)."""
    certs.init_ca(root, common_name=ca_name)
    for r in routers:
        certs.issue_router(root, r)
    for c in clients:
        certs.issue_client(root, c)
    return root


def deploy(rules: dict, pki: Path, out: Path) -> Path:
    """``imocap acl`` on ``rules`` (its certs folder: ``pki``); the output folder."""
    doc = {**rules, "certs": str(pki)}
    generated = acl.parse(doc, out)
    acl.generate(generated, out)
    return out


def start_router(processes, deployment: Path, name: str):
    proc = processes.start(f"router-{name}", "router", "--config", str(deployment / f"router-{name}.json5"))
    proc.wait_for(r"\(ready\)", timeout=20)
    return proc


def client_config(deployment: Path, user: str, **changes):
    """The bus configuration ``imocap acl`` wrote for ``user``; ``changes`` replace fields (e.g. tls)."""
    from dataclasses import replace

    from imocap.bus.config import bus_config, read_file

    cfg = bus_config(read_file(deployment / "clients" / f"{user}.json5"), env={})
    return replace(cfg, **{"open_timeout_s": 5.0, **changes})


def open_client(deployment: Path, user: str, **changes):
    from imocap.bus.session import open_session

    return open_session(client_config(deployment, user, **changes), who=user)


class Received:
    """Keys (and payloads) a plain subscriber got, thread-safe."""

    def __init__(self, session, keyexpr: str) -> None:
        self.items: list[tuple[str, bytes]] = []
        self._lock = threading.Lock()
        self.sub = session.declare_subscriber(keyexpr, self._on)

    def _on(self, sample) -> None:
        with self._lock:
            self.items.append((str(sample.key_expr), sample.payload.to_bytes()))

    def keys(self) -> set[str]:
        with self._lock:
            return {k for k, _ in self.items}


def wait_until(predicate, timeout: float, step: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(step)
    return predicate()


def rules_on_ports(ports: dict[str, int], users: dict[str, dict]) -> dict:
    """A rules document with every router on 127.0.0.1 at ``ports[name]``."""
    sites = {n: {"listen": f"tls/127.0.0.1:{p}"} for n, p in ports.items() if n != "cloud"}
    doc = {"sites": sites, "users": users}
    if "cloud" in ports:
        doc["cloud"] = {"listen": f"tls/127.0.0.1:{ports['cloud']}"}
    return json.loads(json.dumps(doc))
