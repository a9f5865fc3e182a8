"""The shipped router configurations work as written: deploy/router-cloud.json5 (a site router, tcp on the box,
mutual-TLS uplink) links to deploy/router-tls.json5 (a mutual-TLS router, e.g. the cloud's), with certificates
in the 'imocap certs' layout they name; a message published on the box reaches a TLS client of the cloud.
Only the certificate folder and the ports are replaced."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import free_port
from security_helpers import Received, make_pki, wait_until

from imocap.bus.config import BusConfig, read_file
from imocap.bus.session import open_session
from imocap.security.tls import TlsFiles

pytestmark = pytest.mark.integration
DEPLOY = Path(__file__).resolve().parents[2] / "deploy"


def _localised(name: str, out: Path, replacements: dict[str, str]) -> Path:
    text = (DEPLOY / name).read_text()
    for old, new in replacements.items():
        text = text.replace(old, new)
    assert "/etc/imocap" not in text and "0.0.0.0" not in text, f"{name}: a path or port the test does not replace"
    path = out / name
    path.write_text(text)
    read_file(path)  # still valid json5
    return path


def test_site_router_links_to_the_tls_router_as_shipped(processes, tmp_path):
    pki = make_pki(tmp_path / "certs", routers=("edge", "cloud"), clients=("dash",))
    box, cloud = free_port(), free_port()
    subst = {
        "/etc/imocap/certs": str(pki),
        "tcp/127.0.0.1:7447": f"tcp/127.0.0.1:{box}",
        "tls/0.0.0.0:7448": f"tls/127.0.0.1:{cloud}",
        "cloud.example.org:7448": f"127.0.0.1:{cloud}",
    }
    for name in ("router-tls.json5", "router-cloud.json5"):
        proc = processes.start(name, "router", "--config", str(_localised(name, tmp_path, subst)))
        proc.wait_for(r"\(ready\)", timeout=20)
    tls = TlsFiles(str(pki / "ca.pem"), str(pki / "clients/dash/client.pem"), str(pki / "clients/dash/client.key"))
    dash = open_session(BusConfig(connect=(f"tls/127.0.0.1:{cloud}",), tls=tls, open_timeout_s=5.0), who="dash")
    local = open_session(BusConfig(connect=(f"tcp/127.0.0.1:{box}",), open_timeout_s=5.0), who="service")
    try:
        got = Received(dash, "mocap/**")
        assert wait_until(lambda: local.put("mocap/edge/p01/pose", b"p") or got.items, 8.0, step=0.1)
    finally:
        local.close()
        dash.close()


def test_edge_router_file_loads():
    from imocap.bus.config import bus_config, router_defaults

    cfg = bus_config(read_file(DEPLOY / "router-edge.json5"), env={}, defaults=router_defaults())
    assert cfg.mode == "router" and cfg.tls is None
    cfg.to_zenoh()
