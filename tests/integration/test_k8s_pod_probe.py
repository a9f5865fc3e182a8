"""deploy/k8s as local processes: a fusion pod's command and environment (its pod name as host name and instance,
the ConfigMap's file) run against a real router, and the pod's own readiness probe command passes against it."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.integration


def _manifest(file: str, kind: str, name: str) -> dict:
    docs = yaml.safe_load_all((ROOT / "deploy" / "k8s" / file).read_text())
    return next(d for d in docs if d and d["kind"] == kind and d["metadata"]["name"] == name)


def test_a_fusion_pod_as_a_local_process_passes_its_own_probe(processes, router, tmp_path):
    """The fusion StatefulSet's container (its args and environment; the pod name as host name and instance, the
    ConfigMap's file with the test's router) runs, takes shard 1/2 from the name, and its readiness probe's command
    exits 0 — while the same probe for a pod that does not run exits non-zero."""
    (c,) = _manifest("30-fusion.yaml", "StatefulSet", "imocap-fusion")["spec"]["template"]["spec"]["containers"]
    config = tmp_path / "imocap.json5"
    config.write_text(_manifest("10-config.yaml", "ConfigMap", "imocap-config")["data"]["imocap.json5"])
    env = {
        **{e["name"]: e["value"] for e in c["env"] if "value" in e},
        "IMOCAP_CONFIG": str(config),
        "IMOCAP_INSTANCE": "imocap-fusion-1",
        "HOSTNAME": "imocap-fusion-1",
        "IMOCAP_ROUTER": router.endpoint,  # in the pod: bus.connect of the ConfigMap
        "IMOCAP_FUSION_STATE_DIR": str(tmp_path / "state"),  # in the pod: the shared volume
    }
    pod = processes.start("fusion-pod", *c["args"], env=env)
    pod.wait_for(r"fusion: shard 1/2", timeout=60)
    probe = c["readinessProbe"]["exec"]["command"]
    bin_dir = str(Path(sys.executable).parent)
    run_env = {**os.environ, **env, "PATH": f"{bin_dir}:{os.environ['PATH']}"}
    ok = subprocess.run(probe, env=run_env, capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0, ok.stderr
    assert "imocap/alive/fusion/imocap-fusion-1" in ok.stdout
    gone = subprocess.run(
        probe, env={**run_env, "IMOCAP_INSTANCE": "imocap-fusion-7"}, capture_output=True, text=True, timeout=60
    )
    assert gone.returncode != 0 and "no live fusion" in gone.stderr
