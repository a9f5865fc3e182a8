"""imocap acl: the rules file becomes routers' access control and clients' bus sections; bad rules say why."""

import json
from pathlib import Path

import pytest

from imocap.bus.config import read_file
from imocap.cli.main import main
from imocap.security import acl

EXAMPLE = Path(__file__).resolve().parents[2] / "deploy" / "sites.example.json5"


def _policy_keys(router_doc: dict, who: str, message: str, flow: str) -> set[str]:
    """The mocap/ key expressions (lossless @adv ones aside) that ``who`` is allowed ``message`` on."""
    ac = router_doc["bus"]["zenoh"]["access_control"]
    (policy,) = [p for p in ac["policies"] if p["subjects"] == [who]]
    rules = [r for r in ac["rules"] if r["id"] in policy["rules"] and r["permission"] == "allow"]
    keys = {k for r in rules if message in r["messages"] and flow in r["flows"] for k in r["key_exprs"]}
    return {k for k in keys if k.startswith("mocap/") and "@adv" not in k}


def test_example_rules_generate_routers_and_clients(tmp_path, capsys):
    assert main(["acl", "--rules", str(EXAMPLE), "--out", str(tmp_path)]) == 0
    assert "imocap certs issue --dir /etc/imocap/certs --site clinicA" in capsys.readouterr().out
    cloud = read_file(tmp_path / "router-cloud.json5")
    edge_b = read_file(tmp_path / "router-clinicB.json5")
    assert edge_b["bus"]["connect"] == ["tls/cloud.example.org:7448"]
    assert edge_b["bus"]["tls"]["cert"] == "/etc/imocap/certs/sites/clinicB/router.pem"
    assert _policy_keys(cloud, "dash-clinicA", "declare_subscriber", "ingress") == {"mocap/**"}  # may declare...
    assert _policy_keys(cloud, "dash-clinicA", "put", "egress") == {"mocap/clinicA/**"}  # ...gets its site only
    assert _policy_keys(cloud, "store", "declare_queryable", "ingress") >= {"mocap/*/*/history/**"}
    assert _policy_keys(cloud, "dash-clinicA", "declare_queryable", "ingress") == set()
    assert "mocap/clinicA/*/anatomy/calibrate" in _policy_keys(cloud, "dash-clinicA", "query", "ingress")
    assert not any("anatomy" in k for k in _policy_keys(cloud, "dash-clinicB", "query", "ingress"))
    assert _policy_keys(cloud, "dash-clinicB", "query", "ingress") == {
        "mocap/clinicB/*/history",
        "mocap/clinicB/*/history/**",
    }
    assert _policy_keys(edge_b, "ingest-clinicB", "put", "ingress") == {"mocap/clinicB/**/raw"}
    assert "mocap/clinicB/*/pose" in _policy_keys(cloud, "router-clinicB", "put", "ingress")
    assert "mocap/clinicB/**" not in _policy_keys(cloud, "router-clinicB", "put", "ingress")  # raw stays on site
    ac = cloud["bus"]["zenoh"]["access_control"]
    assert ac["default_permission"] == "deny"
    (deny,) = [p for p in ac["policies"] if p["id"] == "no_history_answers"]
    assert "store" not in deny["subjects"] and "dash-clinicA" in deny["subjects"]
    client = read_file(tmp_path / "clients" / "dash-clinicA.json5")
    assert client["bus"]["connect"] == ["tls/cloud.example.org:7448"]
    assert client["bus"]["tls"]["cert"] == "/etc/imocap/certs/clients/dash-clinicA/client.pem"


@pytest.mark.parametrize(
    ("rules", "message"),
    [
        ({"sites": {}}, "sites is missing"),
        ({"sites": {"a": {"listen": "tcp/0.0.0.0:7447"}}}, "tls/ endpoints only"),
        ({"sites": {"a": {}}, "users": {"u": {"role": "admin", "site": "a"}}}, "use one of ingest"),
        ({"sites": {"a": {}}, "users": {"u": {"role": "ingest", "site": "b"}}}, "site 'b' is not in sites"),
        ({"sites": {"a": {}}, "users": {"u": {"role": "dashboard"}}}, "give its site"),
        ({"sites": {"a": {}}, "colour": 1}, "unknown setting"),
        ({"sites": {"cloud": {}}}, "kept for the cloud"),
        ({"sites": {"a": {}}, "users": {"u": {"role": "ingest", "site": "a", "calibrate": True}}}, "a dashboard's"),
    ],
)
def test_bad_rules_say_what_to_write(tmp_path, capsys, rules, message):
    path = tmp_path / "rules.json5"
    path.write_text(json.dumps(rules))
    with pytest.raises(acl.RulesError, match=message):
        acl.parse(rules, tmp_path)
    assert main(["acl", "--rules", str(path), "--out", str(tmp_path / "out")]) == 2
    assert message in capsys.readouterr().err.replace("\n", " ")
