"""The edge + cloud topology as shipped (deploy/edge-cloud/sites.json5, routers on loopback ports): clinicA's
raw samples stay on site while what the pipeline makes crosses to the cloud, over the mutual-TLS link.

A subscription in the cloud must lie inside the site's uplink to cross the link: zenoh's access control denies a
declaration wider than what is allowed as a whole, so ``mocap/clinicA/**`` from the cloud gets nothing of a site
with a narrow uplink (the store's keys in compose.cloud.yaml are the uplink's; deploy/README.md)."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import free_port
from security_helpers import Received, deploy, make_pki, open_client, start_router, wait_until

from imocap.bus.config import read_file
from imocap.bus.lossless import declare_lossless_publisher

pytestmark = pytest.mark.integration

RULES = Path(__file__).resolve().parents[2] / "deploy" / "edge-cloud" / "sites.json5"
RAW, POSE = "mocap/clinicA/p01/imu/head/raw", "mocap/clinicA/p01/pose"


def shipped_rules_on_loopback() -> dict:
    doc = read_file(RULES)
    routers = {"cloud": doc["cloud"], **doc["sites"]}
    for spec in routers.values():
        spec["listen"] = f"tls/127.0.0.1:{free_port()}"
        spec.pop("endpoint", None)
    return doc


def test_raw_stays_on_the_site_and_the_pipelines_results_reach_the_cloud(processes, tmp_path):
    rules = shipped_rules_on_loopback()
    pki = make_pki(tmp_path / "pki", routers=("clinicA", "homeB", "cloud"), clients=tuple(rules["users"]))
    dep = deploy(rules, pki, tmp_path / "generated")
    routers = [start_router(processes, dep, "cloud"), start_router(processes, dep, "clinicA")]
    dash, ingest, pipeline = (open_client(dep, u) for u in ("dash-clinicA", "ingest-clinicA", "pipeline-clinicA"))
    try:
        in_cloud = Received(dash, "mocap/clinicA/*/pose")
        raw_in_cloud = Received(dash, "mocap/clinicA/*/imu/*/raw")  # the dashboard may; the link may not
        on_site = Received(pipeline, "mocap/clinicA/*/imu/*/raw")
        raw = declare_lossless_publisher(ingest, RAW)
        pose = declare_lossless_publisher(pipeline, POSE)
        assert wait_until(lambda: pose.put(b"p") or POSE in in_cloud.keys(), 10.0, step=0.1), "no pose in the cloud"
        assert wait_until(lambda: raw.put(b"r") or RAW in on_site.keys(), 10.0, step=0.1), "no raw on site"
        for _ in range(20):
            raw.put(b"r")
        wait_until(lambda: False, 1.0)
        assert not raw_in_cloud.keys(), "raw crossed the link: the uplink should keep it on site"
        raw.undeclare()
        pose.undeclare()
    finally:
        for s in (dash, ingest, pipeline):
            s.close()
    assert all(r.proc.poll() is None for r in routers)
