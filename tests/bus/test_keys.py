"""Key builders, patterns and the parser; docs/keys.md lists every key."""

from __future__ import annotations

from pathlib import Path

import pytest

from imocap.bus import keys

DOC = Path(__file__).resolve().parents[2] / "docs" / "keys.md"


def test_every_kind_builds_a_key_that_parses_back_to_its_fields():
    for kind in keys.KINDS:
        fields = {"subject": "demo/s01", "sensor": "left_wrist", "service": "ingest", "instance": "edge-1"}
        fields = {k: v for k, v in fields.items() if k in kind.fields or (k == "subject" and "site" in kind.fields)}
        key = keys.build(kind.name, **fields)
        p = keys.parse(key)
        assert p.kind == kind.name
        for k, v in fields.items():
            assert getattr(p, k) == v


def test_named_builders_match_the_design_table():
    assert keys.imu_raw("demo/s01", "left_wrist") == "mocap/demo/s01/imu/left_wrist/raw"
    assert keys.imu_orientation("demo/s01", "head") == "mocap/demo/s01/imu/head/orientation"
    assert keys.pose("clinicA/p7") == "mocap/clinicA/p7/pose"
    assert keys.anatomy_calibrate("a/b") == "mocap/a/b/anatomy/calibrate"
    assert keys.status("ingest", "i1") == "imocap/status/ingest/i1"
    assert keys.alive("ingest", "i1") == "imocap/alive/ingest/i1"


def test_patterns_put_wildcards_where_fields_are_not_given():
    assert keys.pattern("raw") == "mocap/*/*/imu/*/raw"
    assert keys.pattern("raw", subject="demo/s01") == "mocap/demo/s01/imu/*/raw"
    assert keys.pattern("pose", site="demo") == "mocap/demo/*/pose"
    assert keys.site_all("demo") == "mocap/demo/**"


@pytest.mark.parametrize("bad", ["demo", "demo/s01/x", "demo/*", "de mo/s01", "demo/", "/s01", "demo/$x"])
def test_a_bad_subject_is_refused_with_what_to_write(bad):
    with pytest.raises(keys.BadKey, match="site|person|two chunks"):
        keys.imu_raw(bad, "left_wrist")


def test_a_wildcard_sensor_name_is_refused():
    with pytest.raises(keys.BadKey, match="sensor"):
        keys.imu_raw("demo/s01", "*")


def test_foreign_keys_do_not_parse():
    assert keys.parse("mocap/demo/s01/imu/left_wrist/other") is None
    assert keys.parse("something/else") is None
    assert keys.message_for_key("mocap/demo/s01/pose") == "PoseFrame"


def test_docs_keys_md_lists_every_key_and_message():
    text = DOC.read_text()
    for kind in keys.KINDS:
        shown = kind.template.replace("{", "<").replace("}", ">")
        assert f"`{shown}`" in text, f"docs/keys.md lacks {shown}"
        if kind.message:
            assert kind.message in text


def test_a_bundled_batch_has_the_key_it_would_have_alone():
    assert keys.batch_key("mocap/demo/s01/imu/raw", "left_wrist") == keys.imu_raw("demo/s01", "left_wrist")
    assert keys.batch_key(keys.imu_orientation_bundle("a/b"), "x") == "mocap/a/b/imu/x/orientation"
    with pytest.raises(keys.BadKey, match="not a bundle key"):
        keys.batch_key("mocap/demo/s01/pose", "x")
