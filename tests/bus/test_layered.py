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
