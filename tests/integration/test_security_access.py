"""Access control from imocap acl on a real router (mutual TLS, default deny): a member of site A receives nothing
of site B and cannot publish into it, ingest publishes raw only, only the store answers history queries, a member
no rule names gets nothing; every refusal is an 'ACCESS DENIED' line in the router's log."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import free_port
from security_helpers import Received, deploy, make_pki, open_client, rules_on_ports, start_router, wait_until

pytestmark = pytest.mark.integration

USERS = {
    "ingest-siteA": {"role": "ingest", "site": "siteA", "router": "cloud"},
    "ingest-siteB": {"role": "ingest", "site": "siteB", "router": "cloud"},
    "fusion-siteA": {"role": "pipeline", "site": "siteA", "router": "cloud"},
    "dash-siteA": {"role": "dashboard", "site": "siteA", "router": "cloud"},
    "dash-siteB": {"role": "dashboard", "site": "siteB", "router": "cloud"},
    "store": {"role": "store"},
}
RAW_A = "mocap/siteA/p01/imu/left_wrist/raw"
RAW_B = "mocap/siteB/p01/imu/left_wrist/raw"


@pytest.fixture(scope="module")
def pki(tmp_path_factory):
    return make_pki(tmp_path_factory.mktemp("pki"))


@pytest.fixture
def cloud(processes, pki, tmp_path):
    """(deployment folder, router process): one router that every member of both sites connects to."""
    ports = {"siteA": free_port(), "siteB": free_port(), "cloud": free_port()}
    dep = deploy(rules_on_ports(ports, USERS), pki, tmp_path)
    return dep, start_router(processes, dep, "cloud")


@pytest.fixture
def clients(cloud):
    dep, _ = cloud
    opened = {}

    def open_(user, **changes):
        opened[user] = open_client(dep, user, **changes)
        return opened[user]

    yield open_
    for s in opened.values():
        s.close()


def test_sites_are_separate_and_ingest_publishes_raw_only(cloud, clients):
    _, router = cloud
    dash_session = clients("dash-siteA")
    dash_a = Received(dash_session, "mocap/siteA/**")
    dash_a_into_b = Received(dash_session, "mocap/siteB/**")
    dash_b = Received(clients("dash-siteB"), "mocap/siteB/**")
    ingest_a, ingest_b = clients("ingest-siteA"), clients("ingest-siteB")

    def publish() -> None:
        ingest_a.put(RAW_A, b"a")
        ingest_a.put(RAW_B, b"a-into-b")  # denied: another site
        ingest_a.put("mocap/siteA/p01/pose", b"a-pose")  # denied: ingest publishes raw only
        ingest_b.put(RAW_B, b"b")

    assert wait_until(lambda: publish() or (RAW_A in dash_a.keys() and RAW_B in dash_b.keys()), 8.0, step=0.1)
    publish()
    router.wait_for(
        r"ACCESS DENIED: certificate CN ingest-siteA may not send put on mocap/siteB/p01/imu/left_wrist/raw", 5
    )
    router.wait_for(r"ACCESS DENIED: certificate CN ingest-siteA may not send put on mocap/siteA/p01/pose", 5)
    router.wait_for(
        r"ACCESS DENIED: certificate CN dash-siteA may not receive put on mocap/siteB/p01/imu/left_wrist/raw", 5
    )
    assert dash_a.keys() == {RAW_A}
    assert {p for _, p in dash_b.items} == {b"b"}
    assert dash_a_into_b.items == []


def test_only_the_store_answers_history_and_a_stranger_gets_nothing(cloud, clients, pki):
    from imocap.security.tls import TlsFiles

    _, router = cloud
    history = "mocap/siteA/p01/history"
    for user in ("store", "fusion-siteA"):  # fusion's queryable is refused: only the store answers
        session = clients(user)
        session.declare_queryable(history + "/**", lambda q, who=user: q.reply(history + "/x", who.encode()))
    stranger_cert = TlsFiles(
        ca=str(pki / "ca.pem"),
        cert=str(pki / "clients/stranger/client.pem"),
        key=str(pki / "clients/stranger/client.key"),
    )
    dash = clients("dash-siteA")

    def answers(session) -> list[bytes]:
        return [r.ok.payload.to_bytes() for r in session.get(history + "/**", timeout=1.0) if r.ok is not None]

    assert wait_until(lambda: answers(dash) == [b"store"], 6.0, step=0.2)
    router.wait_for(
        r"ACCESS DENIED: certificate CN fusion-siteA may not send declare queryable on mocap/siteA/p01/history", 5
    )
    strange = open_client(cloud[0], "dash-siteA", tls=stranger_cert)  # dash's settings, a name in no rules
    try:
        got = Received(strange, "mocap/siteA/**")
        control = Received(dash, "mocap/siteA/**")
        assert answers(strange) == []
        ingest = clients("ingest-siteA")
        assert wait_until(lambda: ingest.put(RAW_A, b"a") or control.items, 5.0, step=0.1)
        router.wait_for(r"ACCESS DENIED: a member \(zenoh id [0-9a-f]+\) matches no access-control subject", 5)
        assert got.items == []
    finally:
        strange.close()


def test_the_real_store_archives_and_answers_only_its_sites_dashboards(cloud, clients, processes, tmp_path):
    """``imocap store serve`` with its generated bus section: its ``mocap/**`` subscription and
    ``mocap/*/*/history/**`` queryable pass; a lossless raw stream of site A is archived; site A's dashboard gets
    it back from history, site B's dashboard asking for site A's history gets nothing."""
    from imocap.bus.codec import ImuSamples, encode_imu
    from imocap.bus.lossless import declare_lossless_publisher
    from services.store.history import query_history

    dep, router = cloud
    store = processes.start(
        "store", "store", "serve", "--dir", str(tmp_path / "rec"), "--flush-s", "0.2",
        "--config", str(dep / "clients" / "store.json5"),
    )  # fmt: skip
    store.wait_for("store: recording", timeout=30)
    pub = declare_lossless_publisher(clients("ingest-siteA"), RAW_A)
    t = np.arange(10, dtype=np.int64) * 1_000_000
    z = np.zeros((10, 3))
    dash_a, dash_b = clients("dash-siteA"), clients("dash-siteB")

    def archived() -> int:
        pub.put(encode_imu(ImuSamples("siteA/p01", "left_wrist", t, z, z, z)))
        return len(query_history(dash_a, "siteA/p01", timeout=2.0).items)

    assert wait_until(lambda: archived() > 0, 10.0, step=0.3), store.output
    assert query_history(dash_b, "siteA/p01", timeout=1.0).items == []
    router.wait_for(r"ACCESS DENIED: certificate CN dash-siteB may not send query on mocap/siteA/p01/history", 5)
    assert "ACCESS DENIED: certificate CN store" not in router.output
