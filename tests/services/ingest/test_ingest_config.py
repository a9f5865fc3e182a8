"""The ingest configuration's numbers and true/false settings: a null, a wrong type or a value out of range in
the json5 file is a ConfigError that names the file and the setting (never a TypeError or ValueError from
int()/float()), and a file that spells out the defaults gives exactly the defaults (fast; no router)."""

from __future__ import annotations

import dataclasses

import pytest

from imocap.bus.config import ConfigError, read_file
from services.ingest.config import IngestConfig, load_ingest_config

#: Every numeric and true/false setting of the ingest section with its documented default.
DEFAULTS_FILE = """// the ingest defaults, spelled out
{
  ingest: {
    port: "socket://127.0.0.1:5760",
    baudrate: 3000000,
    hub_id: null,
    acc_range_g: 16,
    gyr_range_dps: 2000,
    batch_samples: 10,
    max_batch_latency_ms: 20,
    node_timeout_s: 1.0,
    reopen_initial_s: 0.1,
    reopen_max_s: 2.0,
    send_start: true,
    read_size: 65536,
  },
}
"""


def _load_file(tmp_path, body: str, env=None) -> tuple[IngestConfig, str]:
    f = tmp_path / "site.json5"
    f.write_text(body)
    return load_ingest_config(read_file(f), env or {}, source_file=str(f)), str(f)


def _error(tmp_path, settings: str) -> tuple[str, str]:
    """The ConfigError message for an ingest section with a port and ``settings``, and the file's path."""
    with pytest.raises(ConfigError) as e:
        _load_file(tmp_path, '{ingest: {port: "socket://127.0.0.1:5760", ' + settings + "}}")
    return str(e.value), str(tmp_path / "site.json5")


def test_a_file_spelling_out_the_defaults_gives_the_same_configuration_as_no_file(tmp_path):
    cfg, path = _load_file(tmp_path, DEFAULTS_FILE)
    bare = load_ingest_config({}, {}, port="socket://127.0.0.1:5760")
    assert dataclasses.replace(cfg, source_file=None) == bare
    # the values and their types are the documented ones (the service does int arithmetic on the counts)
    assert (cfg.baudrate, cfg.batch_samples, cfg.read_size, cfg.hub_id) == (3_000_000, 10, 65536, None)
    assert all(type(v) is int for v in (cfg.baudrate, cfg.batch_samples, cfg.read_size))
    assert (cfg.max_batch_latency_ms, cfg.node_timeout_s, cfg.reopen_initial_s, cfg.reopen_max_s) == (
        20.0,
        1.0,
        0.1,
        2.0,
    )
    assert cfg.send_start is True and cfg.source_file == path
    assert {(n.part.acc_range_g, n.part.gyr_range_dps) for n in cfg.nodes.values()} == {(16, 2000)}


def test_good_values_other_than_the_defaults_are_kept(tmp_path):
    cfg, _ = _load_file(
        tmp_path,
        '{ingest: {port: "x", baudrate: 115200, hub_id: 0, batch_samples: "5", max_batch_latency_ms: 0, '
        "node_timeout_s: 0.25, reopen_max_s: 3e0, send_start: false, read_size: 4096.0, acc_range_g: 8, "
        'nodes: {"1": {sensor: "head", gyr_range_dps: 500}}}}',
    )
    assert (cfg.baudrate, cfg.hub_id, cfg.batch_samples, cfg.read_size) == (115200, 0, 5, 4096)
    assert (cfg.max_batch_latency_ms, cfg.node_timeout_s, cfg.reopen_max_s) == (0.0, 0.25, 3.0)
    assert cfg.send_start is False
    assert (cfg.nodes[1].part.acc_range_g, cfg.nodes[1].part.gyr_range_dps) == (8, 500)


@pytest.mark.parametrize(
    "key, kind",
    [
        ("baudrate", "a whole number"),
        ("batch_samples", "a whole number"),
        ("read_size", "a whole number"),
        ("acc_range_g", "a whole number"),
        ("gyr_range_dps", "a whole number"),
        ("max_batch_latency_ms", "a number"),
        ("node_timeout_s", "a number"),
        ("reopen_initial_s", "a number"),
        ("reopen_max_s", "a number"),
        ("send_start", "true or false"),
    ],
)
def test_a_null_is_a_config_error_naming_the_file_and_the_setting(tmp_path, key, kind):
    msg, path = _error(tmp_path, f"{key}: null")
    assert msg == f"{path}: ingest.{key} must be {kind} (got None)"


@pytest.mark.parametrize(
    "settings, expected",
    [
        ('reopen_max_s: "fast"', "ingest.reopen_max_s must be a number (got 'fast')"),
        ('baudrate: "fast"', "ingest.baudrate must be a whole number (got 'fast')"),
        ("baudrate: 115200.5", "ingest.baudrate must be a whole number (got 115200.5)"),
        ("batch_samples: true", "ingest.batch_samples must be a whole number (got True)"),
        ("node_timeout_s: true", "ingest.node_timeout_s must be a number (got True)"),
        ("read_size: [4096]", "ingest.read_size must be a whole number (got [4096])"),
        ('hub_id: "one"', "ingest.hub_id must be a whole number (got 'one')"),
        ('send_start: "yes please"', "ingest.send_start must be true or false (got 'yes please')"),
        ("send_start: 0", "ingest.send_start must be true or false (got 0)"),
        ('nodes: {"1": {sensor: "head", acc_range_g: "16g"}}', "ingest.nodes.1.acc_range_g must be a whole number"),
        ('nodes: {"1": {sensor: "head"}}, ble: [{address: "C0:FF:EE:00:00:01", node: "one"}]', "ingest.ble[0].node"),
        ("ble: [7]", "ingest.ble[0] must be like {address:"),
        ('ble: {address: "C0:FF:EE:00:00:01", node: 1}', "ingest.ble must be a list of BLE nodes"),
    ],
)
def test_a_value_of_the_wrong_type_is_a_config_error_naming_the_setting(tmp_path, settings, expected):
    msg, path = _error(tmp_path, settings)
    assert msg.startswith(f"{path}: ") and expected in msg


@pytest.mark.parametrize(
    "settings, expected",
    [
        ("reopen_max_s: -2", "ingest.reopen_max_s must be > 0 (got -2)"),
        ("reopen_initial_s: 0", "ingest.reopen_initial_s must be > 0 (got 0)"),
        ("node_timeout_s: -1.5", "ingest.node_timeout_s must be > 0 (got -1.5)"),
        ("max_batch_latency_ms: -20", "ingest.max_batch_latency_ms must be ≥ 0 (got -20)"),
        ("baudrate: -9600", "ingest.baudrate must be ≥ 1 (got -9600)"),
        ("batch_samples: 0", "ingest.batch_samples must be ≥ 1 (got 0)"),
        ("read_size: -1", "ingest.read_size must be ≥ 1 (got -1)"),
        ("hub_id: -1", "ingest.hub_id must be 0–255 (got -1)"),
        ("hub_id: 256", "ingest.hub_id must be 0–255 (got 256)"),
        ("acc_range_g: -16", "ingest.acc_range_g must be ≥ 1 (got -16)"),
        (
            'nodes: {"1": {sensor: "head"}}, ble: [{address: "C0:FF:EE:00:00:01", node: 0}]',
            "ingest.ble[0].node must be 1–255 (got 0)",
        ),
    ],
)
def test_a_negative_or_out_of_range_number_says_the_bound(tmp_path, settings, expected):
    msg, path = _error(tmp_path, settings)
    assert msg == f"{path}: {expected}"


def test_a_quoted_false_is_refused_rather_than_read_as_true(tmp_path):
    # bool("false") is True: the old reading sent START to a hub the file said not to
    msg, path = _error(tmp_path, 'send_start: "false"')
    assert (
        msg == f"{path}: ingest.send_start must be true or false (got 'false'); write send_start: false without quotes"
    )
    msg, _ = _error(tmp_path, 'send_start: "TRUE"')
    assert msg.endswith("write send_start: true without quotes")


def test_a_range_the_part_does_not_have_is_still_the_part_models_message(tmp_path):
    msg, path = _error(tmp_path, "acc_range_g: 3")
    assert msg.startswith(f"{path}: node 1: icm20602_mmc3416:")


def test_the_cli_prints_one_line_and_exits_2_for_a_null_in_the_file(tmp_path, capsys):
    from imocap.cli.main import main

    f = tmp_path / "bad.json5"
    f.write_text('{ingest: {port: "socket://127.0.0.1:1", baudrate: null}}')
    assert main(["ingest", "--config", str(f)]) == 2
    err = capsys.readouterr().err
    assert err == f"imocap: {f}: ingest.baudrate must be a whole number (got None)\n"
