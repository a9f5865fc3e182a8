"""An edge router and a cloud router linked by mutual TLS (configurations from imocap acl): a pose published at
the edge reaches a cloud subscriber; a router with a certificate of another CA, or a client without one, is
refused, and the cloud router's log says why."""

from __future__ import annotations

import pytest
from conftest import free_port
from security_helpers import Received, deploy, make_pki, open_client, rules_on_ports, start_router, wait_until

from imocap.bus.lossless import declare_lossless_publisher
from imocap.bus.session import BusError
from imocap.security.tls import TlsFiles

pytestmark = pytest.mark.integration

USERS = {
    "fusion-siteA": {"role": "pipeline", "site": "siteA"},
    "dash-siteA": {"role": "dashboard", "site": "siteA", "router": "cloud"},
}
POSE = "mocap/siteA/p01/pose"


@pytest.fixture(scope="module")
def pki(tmp_path_factory):
    return make_pki(tmp_path_factory.mktemp("pki"))


@pytest.fixture(scope="module")
def rogue_pki(tmp_path_factory):
    """Another CA that issued certificates with the same names."""
    return make_pki(tmp_path_factory.mktemp("rogue"), ca_name="rogue-ca")


def _publish_until_received(edge_session, received: Received, timeout: float) -> bool:
    pub = declare_lossless_publisher(edge_session, POSE)
    try:
        return wait_until(lambda: pub.put(b"pose") or POSE in received.keys(), timeout, step=0.1)
    finally:
        pub.undeclare()


def test_pose_crosses_the_mutual_tls_link(processes, pki, tmp_path):
    ports = {"siteA": free_port(), "cloud": free_port()}
    dep = deploy(rules_on_ports(ports, USERS), pki, tmp_path)
    routers = [start_router(processes, dep, "cloud"), start_router(processes, dep, "siteA")]
    dash = open_client(dep, "dash-siteA")
    edge = open_client(dep, "fusion-siteA")
    try:
        got = Received(dash, "mocap/siteA/**")
        assert _publish_until_received(edge, got, timeout=8.0), "the pose never reached the cloud subscriber"
    finally:
        edge.close()
        dash.close()
    for r in routers:  # the generated rules allow everything the lossless publisher and subscriber need
        assert "ACCESS DENIED" not in r.output, r.output


def test_a_router_of_another_ca_and_a_client_without_certificate_are_refused(processes, pki, rogue_pki, tmp_path):
    ports = {"siteA": free_port(), "cloud": free_port()}
    rules = rules_on_ports(ports, USERS)
    dep = deploy(rules, pki, tmp_path / "good")
    rogue = deploy(rules, rogue_pki, tmp_path / "rogue")
    cloud = start_router(processes, dep, "cloud")
    start_router(processes, rogue, "siteA")  # links to the real cloud with the rogue CA's certificate
    cloud.wait_for(r"TLS REFUSED: .*(UnknownIssuer|UnknownCA)", timeout=8)
    dash = open_client(dep, "dash-siteA")
    edge = open_client(rogue, "fusion-siteA")
    try:
        got = Received(dash, "mocap/siteA/**")
        assert not _publish_until_received(edge, got, timeout=2.0), "data crossed a link the cloud should refuse"
    finally:
        edge.close()
        dash.close()
    ca_only = TlsFiles(ca=str(pki / "ca.pem"))
    with pytest.raises(BusError, match="TLS"):
        open_client(dep, "dash-siteA", tls=ca_only, open_timeout_s=1.0)
    cloud.wait_for(r"TLS REFUSED: .*(peer sent no certificates|CertificateRequired)", timeout=5)
