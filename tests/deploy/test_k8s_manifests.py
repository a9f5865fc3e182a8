"""deploy/k8s: every manifest valid against the Kubernetes schemas (offline, kubernetes-validate), consistent with
itself (shards = replicas, probes name the container's own service, every ConfigMap and claim it mounts exists),
and its configuration accepted by the services' loaders. That the probes are real (a pod's command, environment
and probe run as local processes): tests/integration/test_k8s_pod_probe.py."""

from __future__ import annotations

import re
from functools import cache
from pathlib import Path

import json5
import kubernetes_validate
import pytest
import yaml

from imocap.bus.config import bus_config
from imocap.cli.main import main as imocap_main

ROOT = Path(__file__).resolve().parents[2]
K8S = ROOT / "deploy" / "k8s"
#: The Kubernetes version the manifests are checked against (schemas bundled with kubernetes-validate).
K8S_VERSION = "1.30.0"
#: Secrets the manifests mount; made by hand from 'imocap certs' (deploy/README.md names them).
SECRETS = {"imocap-ca", "imocap-cloud-router"}
SHARDED = {"fusion": "IMOCAP_FUSION_SHARD", "anatomy": "IMOCAP_ANATOMY_SHARD", "pose": "IMOCAP_POSE_SHARD"}


@cache
def documents() -> tuple[dict, ...]:
    docs = []
    for path in sorted(K8S.glob("*.yaml")):
        docs += [d for d in yaml.safe_load_all(path.read_text()) if d]
    return tuple(docs)


def by_kind(kind: str) -> dict[str, dict]:
    return {d["metadata"]["name"]: d for d in documents() if d["kind"] == kind}


def workloads() -> list[dict]:
    return [d for d in documents() if d["kind"] in ("Deployment", "StatefulSet")]


def container(w: dict) -> dict:
    (c,) = w["spec"]["template"]["spec"]["containers"]
    return c


def env_of(c: dict) -> dict[str, str]:
    return {e["name"]: e["value"] for e in c.get("env", []) if "value" in e}


def test_every_manifest_is_valid_against_the_kubernetes_schemas_offline():
    docs = documents()
    assert {d["kind"] for d in docs} >= {"Deployment", "StatefulSet", "Service", "ConfigMap", "PersistentVolumeClaim"}
    for d in docs:
        kubernetes_validate.validate(d, K8S_VERSION, strict=True)  # raises ValidationError naming the field
    bad = dict(by_kind("StatefulSet")["imocap-fusion"])
    bad["spec"] = {**bad["spec"], "replicas": "two"}
    with pytest.raises(kubernetes_validate.ValidationError):
        kubernetes_validate.validate(bad, K8S_VERSION, strict=True)


def test_the_set_runs_what_the_issue_asks_for():
    deployments, sets = by_kind("Deployment"), by_kind("StatefulSet")
    assert set(deployments) == {"imocap-router"} and "imocap-router" in by_kind("Service")
    assert set(sets) == {"imocap-fusion", "imocap-anatomy", "imocap-pose", "imocap-store"}
    claims = sets["imocap-store"]["spec"]["volumeClaimTemplates"]
    assert [c["metadata"]["name"] for c in claims] == ["recordings"]
    for name, s in sets.items():
        assert s["spec"]["serviceName"] in by_kind("Service"), f"{name}: no governing Service"


def test_sharded_sets_take_their_shard_from_the_pod_ordinal_with_n_equal_to_replicas():
    for w in workloads():
        service = container(w)["args"][0]
        if service not in SHARDED:
            continue
        shard = env_of(container(w))[SHARDED[service]]
        assert w["kind"] == "StatefulSet" and shard == f"ordinal/{w['spec']['replicas']}", (w["metadata"], shard)


def test_probes_ask_for_the_containers_own_service_and_instance():
    for w in workloads():
        c = container(w)
        service = c["args"][0]
        for probe in ("readinessProbe", "livenessProbe"):
            cmd = " ".join(c[probe]["exec"]["command"])
            assert re.search(rf"imocap health {service}\b", cmd), (service, probe, cmd)
            if service != "router":
                assert '--instance "$IMOCAP_INSTANCE"' in cmd, (service, probe, cmd)
                field = next(e for e in c["env"] if e["name"] == "IMOCAP_INSTANCE")["valueFrom"]["fieldRef"]
                assert field["fieldPath"] == "metadata.name"


def test_mounted_config_maps_claims_and_secrets_exist_or_are_the_documented_secrets():
    maps, claims = by_kind("ConfigMap"), by_kind("PersistentVolumeClaim")
    readme = (ROOT / "deploy" / "README.md").read_text()
    for w in workloads():
        for v in w["spec"]["template"]["spec"].get("volumes", []):
            if "configMap" in v:
                assert v["configMap"]["name"] in maps, v
            if "persistentVolumeClaim" in v:
                assert v["persistentVolumeClaim"]["claimName"] in claims, v
            if "secret" in v:
                assert v["secret"]["secretName"] in SECRETS and v["secret"]["secretName"] in readme, v


def test_the_config_maps_are_accepted_by_the_router_and_every_service():
    from services.anatomy.config import load_anatomy_config
    from services.fusion.config import load_fusion_config
    from services.pose.config import load_pose_config
    from services.store.config import load_store_config

    doc = json5.loads(by_kind("ConfigMap")["imocap-config"]["data"]["imocap.json5"])
    assert bus_config(doc, {}).connect == ("tcp/imocap-router:7447",)
    assert str(load_fusion_config(doc, {}).state_dir) == "/var/lib/imocap/fusion"
    assert str(load_anatomy_config(doc, {}).state_dir) == "/var/lib/imocap/anatomy"
    load_pose_config(doc, {})
    assert str(load_store_config(doc, {}).dir) == "/var/lib/imocap/recordings"
    router = json5.loads(by_kind("ConfigMap")["imocap-router"]["data"]["router.json5"])
    cfg = bus_config(router, {}, mode="router")
    assert cfg.mode == "router" and cfg.listen == ("tcp/0.0.0.0:7447", "tls/0.0.0.0:7448")
    mounts = {m["mountPath"] for m in container(by_kind("Deployment")["imocap-router"])["volumeMounts"]}
    for path in (cfg.tls.ca, cfg.tls.cert, cfg.tls.key):  # mutual TLS, its files where the Secrets are mounted
        assert str(Path(path).parent) in mounts, path
    assert cfg.tls.zenoh_settings("router")["transport/link/tls/enable_mtls"] is True


def test_every_container_command_is_an_imocap_command(capsys):
    for w in workloads():
        assert imocap_main([*container(w)["args"], "--help"]) == 0, container(w)["args"]
    capsys.readouterr()
