"""Layered service settings: the file's section, then the environment, then flags (later wins); a wrong value
is a ConfigError that names the setting and where it came from."""

from __future__ import annotations

import pytest

from imocap.bus.config import ConfigError, read_file
from imocap.bus.layered import Layered

KNOWN = {"port", "rate_hz", "wait_ms"}


def _layers(tmp_path, env=None):
    f = tmp_path / "site.json5"
    f.write_text('{demo: {port: "file", rate_hz: 100, wait_ms: 0}, // comment\n}')
    return Layered.of("demo", read_file(f), env or {}, known=KNOWN, source_file=str(f)), str(f)


def test_flag_beats_environment_beats_file_beats_default(tmp_path):
    s, _ = _layers(tmp_path, {"DEMO_PORT": "env"})
    assert s.pick("port", None, "DEMO_PORT", "default") == "env"
    assert s.pick("port", "flag", "DEMO_PORT", "default") == "flag"
    assert s.pick("port", None, "NOT_SET", "default") == "file"
    assert s.pick("absent", None, "NOT_SET", "default") == "default"
    # an empty flag or variable is not given: the next layer answers
    s, _ = _layers(tmp_path, {"DEMO_PORT": ""})
    assert s.pick("port", "", "DEMO_PORT", "default") == "file"


def test_no_section_no_file_and_environment_default_to_os_environ(tmp_path, monkeypatch):
    monkeypatch.setenv("DEMO_PORT", "from-os")
    s = Layered.of("demo", None, None, known=KNOWN)
    assert s.file == {} and s.where == "the demo configuration"
    assert s.pick("port", None, "DEMO_PORT") == "from-os"
    assert Layered.of("demo", {"other": {"x": 1}}, {}, known=KNOWN).file == {}


def test_number_flag_beats_file_and_a_zero_flag_is_checked_not_skipped(tmp_path):
    s, _ = _layers(tmp_path)
    assert s.number("rate_hz", None, 50.0) == 100.0
    assert s.number("rate_hz", 250, 50.0) == 250.0
    assert s.number("absent", None, 50.0) == 50.0
    assert s.number("wait_ms", None, 2.0, allow_zero=True) == 0.0
    with pytest.raises(ConfigError, match=r"demo\.rate_hz must be > 0 \(got 0\)"):
        s.number("rate_hz", 0, 50.0)


@pytest.mark.parametrize("value", ["fast", None, [1.0]])
def test_a_value_that_is_not_a_number_names_the_setting_and_the_file(tmp_path, value):
    s, path = _layers(tmp_path)
    with pytest.raises(ConfigError) as e:
        s.positive("rate_hz", value)
    assert str(e.value) == f"{path}: demo.rate_hz must be a number (got {value!r})"


def test_out_of_range_numbers_say_the_bound():
    s = Layered.of("demo", {}, {}, known=KNOWN)
    with pytest.raises(ConfigError, match=r"^the demo configuration: demo\.wait_ms must be ≥ 0 \(got -1\)$"):
        s.positive("wait_ms", -1, allow_zero=True)
    with pytest.raises(ConfigError, match=r"demo\.wait_ms must be > 0 \(got 0\)"):
        s.positive("wait_ms", "0")
    assert s.positive("wait_ms", "2.5") == 2.5


def test_unknown_settings_are_named_with_the_known_ones(tmp_path):
    with pytest.raises(ConfigError) as e:
        Layered.of("demo", {"demo": {"prot": 1, "port": "x"}}, {}, known=KNOWN, source_file="site.json5")
    assert str(e.value) == "site.json5: unknown demo setting(s) ['prot']; known: port, rate_hz, wait_ms"


def test_booleans_flag_beats_environment_beats_file_and_the_environment_may_say_yes_or_1():
    s = Layered.of("demo", {"demo": {"start": False}}, {"DEMO_START": " Yes "}, known={"start"})
    assert s.boolean("start", None, "DEMO_START", True) is True
    assert s.boolean("start", False, "DEMO_START", True) is False
    assert s.boolean("start", None, "NOT_SET", True) is False
    assert s.boolean("absent", None, "NOT_SET", True) is True
    for text, value in [("true", True), ("1", True), ("YES", True), ("false", False), ("0", False), ("no", False)]:
        assert Layered.of("demo", {}, {"V": text}, known=()).boolean("x", None, "V") is value
    # a blank variable is not given: the file answers
    assert Layered.of("demo", {"demo": {"x": True}}, {"V": " "}, known={"x"}).boolean("x", None, "V") is True


@pytest.mark.parametrize("text", ["maybe", "2", "on?", "truee"])
def test_an_environment_boolean_that_is_no_known_word_names_the_variable_and_the_setting(text):
    s = Layered.of("demo", {}, {"DEMO_START": text}, known=())
    with pytest.raises(ConfigError) as e:
        s.boolean("start", None, "DEMO_START", True)
    assert str(e.value) == (
        f"environment variable DEMO_START={text!r}: demo.start must be true or false (also 1/yes or 0/no)"
    )


@pytest.mark.parametrize("value", [None, "false", "no", 0, 1, [True]])
def test_a_file_boolean_must_be_json5_true_or_false(value):
    s = Layered.of("demo", {"demo": {"start": value}}, {}, known={"start"}, source_file="site.json5")
    with pytest.raises(ConfigError) as e:
        s.boolean("start", None, None, True)
    assert str(e.value).startswith(f"site.json5: demo.start must be true or false (got {value!r})")


def test_whole_numbers_accept_integral_floats_and_strings_and_refuse_fractions_booleans_and_nulls():
    s = Layered.of("demo", {"demo": {"n": 3e6}}, {}, known={"n"})
    assert s.integer("n", None, 10) == 3_000_000 and type(s.integer("n", None, 10)) is int
    assert s.integer("n", 7, 10) == 7 and s.integer("absent", None, 10) == 10
    assert s.whole("n", " 12 ") == 12 and s.whole("n", 0, low=0) == 0
    for bad in [2.5, True, None, "fast", "1e400", float("nan"), [1]]:
        with pytest.raises(ConfigError, match=r"^the demo configuration: demo\.n must be a whole number \(got "):
            s.whole("n", bad)
    with pytest.raises(ConfigError, match=r"demo\.n must be ≥ 1 \(got 0\)$"):
        s.integer("n", 0, 10)
    with pytest.raises(ConfigError, match=r"demo\.n must be 0–255 \(got 256\)$"):
        s.whole("n", 256, low=0, high=255)


def test_true_and_false_are_not_numbers():
    s = Layered.of("demo", {}, {}, known=())
    with pytest.raises(ConfigError, match=r"demo\.rate_hz must be a number \(got True\)"):
        s.positive("rate_hz", True)
