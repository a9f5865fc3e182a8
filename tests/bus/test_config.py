"""Configuration: file, then environment, then flags; mistakes say what to write instead."""

from __future__ import annotations

import pytest

from imocap.bus.config import DEFAULT_ROUTER, BusConfig, ConfigError, bus_config, read_file, router_defaults


def test_defaults_are_a_client_of_the_local_router_without_multicast():
    c = bus_config({}, {})
    assert c.mode == "client" and c.connect == (DEFAULT_ROUTER,) and not c.multicast_scouting
    z = c.to_zenoh()
    assert '"enabled":false' in z.get_json("scouting/multicast").replace(" ", "")


def test_file_then_environment_then_flags(tmp_path):
    f = tmp_path / "c.json5"
    f.write_text('{bus: {router: "tcp/10.0.0.1:7447", zenoh: {"transport/link/tx/lease": 2000}}, // comment\n}')
    doc = read_file(f)
    assert bus_config(doc, {}).connect == ("tcp/10.0.0.1:7447",)
    assert bus_config(doc, {"IMOCAP_ROUTER": "tcp/127.0.0.2:1,tcp/127.0.0.3:2"}).connect == (
        "tcp/127.0.0.2:1",
        "tcp/127.0.0.3:2",
    )
    assert bus_config(doc, {"IMOCAP_ROUTER": "tcp/127.0.0.2:1"}, router="tcp/127.0.0.9:9").connect == (
        "tcp/127.0.0.9:9",
    )
    assert bus_config(doc, {}).to_zenoh().get_json("transport/link/tx/lease") == "2000"


def test_router_defaults_listen_locally_and_open_fast():
    c = bus_config({}, {}, mode="router", defaults=router_defaults())
    assert c.listen == (DEFAULT_ROUTER,) and c.connect == ()
    assert c.to_zenoh().get_json("scouting/delay") == "0"


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"router": "127.0.0.1:7447"}, "PROTOCOL/ADDRESS:PORT"),
        ({"mode": "server"}, "one of client, peer, router"),
    ],
)
def test_bad_settings_say_what_to_write(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        bus_config({}, {}, **kwargs)


def test_unknown_bus_setting_and_refused_zenoh_key_are_named():
    with pytest.raises(ConfigError, match="unknown setting"):
        bus_config({"bus": {"routr": "x"}}, {})
    with pytest.raises(ConfigError, match="gateway"):
        BusConfig(zenoh={"no/such/key": 1}).to_zenoh()


def test_unreadable_files_are_reported(tmp_path):
    with pytest.raises(ConfigError, match="no configuration file"):
        read_file(tmp_path / "missing.json5")
    (tmp_path / "bad.json5").write_text("{bus: ")
    with pytest.raises(ConfigError, match="not valid json5"):
        read_file(tmp_path / "bad.json5")


@pytest.mark.parametrize("name", ["router-edge.json5", "router-cloud.json5", "router-tls.json5"])
def test_shipped_router_configs_make_zenoh_configs(name):
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "deploy" / name
    c = bus_config(read_file(path), {}, mode="router", defaults=router_defaults())
    assert c.mode == "router" and c.listen
    c.to_zenoh()
