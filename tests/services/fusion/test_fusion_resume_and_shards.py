"""Which replica owns a sensor, when a saved state is resumed, and what the configuration accepts."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from imocap.bus.config import ConfigError
from imocap.core.fusion.state import Ekf2State
from services.fusion import checkpoint as ckpt
from services.fusion.config import load_fusion_config
from services.fusion.resume import estimate_rate_hz

SITES = ("demo", "clinicA", "clinicB", "home-3")
SENSORS = ("left_wrist", "right_wrist", "left_lower_leg", "right_lower_leg", "head", "pelvis")


def test_replicas_partition_many_sensors_with_none_missing_or_twice_for_1_to_5_shards():
    names = [(f"{site}/p{p:03d}", s) for site in SITES for p in range(40) for s in SENSORS]  # 960 sensors
    for n in range(1, 6):
        cfgs = [load_fusion_config({}, {}, shard=f"{i}/{n}", state_dir="none") for i in range(n)]
        owners = [[i for i, c in enumerate(cfgs) if c.owns(subj, sensor)] for subj, sensor in names]
        assert all(len(o) == 1 for o in owners), f"n={n}: a sensor with {min(map(len, owners))} or more owners"
        counts = np.bincount([o[0] for o in owners], minlength=n)
        # a hash split: each share within 25 % of 960/n (binomial σ is ≤ 3.3 % of the share here)
        assert np.all(np.abs(counts - len(names) / n) < 0.25 * len(names) / n), counts


@settings(max_examples=50, deadline=None)
@given(
    person=st.from_regex(r"[a-z0-9][a-z0-9_\-]{0,10}", fullmatch=True),
    sensor=st.from_regex(r"[a-z][a-z_]{0,15}", fullmatch=True),
    n=st.integers(1, 5),
)
def test_exactly_one_replica_owns_any_sensor_name(person, sensor, n):
    cfgs = [load_fusion_config({}, {}, shard=f"{i}/{n}", state_dir="none") for i in range(n)]
    assert sum(c.owns(f"demo/{person}", sensor) for c in cfgs) == 1


def _ck(t_last=10_000_000_000, wall_ns=1_000_000_000_000, filter="ekf2/0", params="{}", rx_last=0):
    return ckpt.Checkpoint("demo/s01", "head", Ekf2State.initial(1, 100.0), t_last, rx_last, wall_ns, filter, params)


def test_a_recent_state_with_a_short_hub_gap_is_resumed():
    d = ckpt.decide(
        _ck(), 10_010_000_000, filter="ekf2", params_json="{}", max_age_s=5, max_gap_s=5, now_wall_ns=1_002_000_000_000
    )
    assert d.resume and d.age_s == pytest.approx(2.0) and d.gap_s == pytest.approx(0.01)


@pytest.mark.parametrize(
    "first_t, now, kw, why",
    [
        (10_010_000_000, 1_010_000_000_000, {}, "too old"),  # 10 s wall age > 5 s
        (17_000_000_000, 1_001_000_000_000, {}, "missing"),  # 7 s of hub time without samples
        (3_000_000_000, 1_001_000_000_000, {}, "went back"),  # hub restarted
        (10_010_000_000, 1_001_000_000_000, {"filter": "ekf1"}, "filter"),
        (10_010_000_000, 1_001_000_000_000, {"params_json": '{"gyro_noise": 1}'}, "parameters"),
    ],
)
def test_an_old_distant_or_foreign_state_is_not_resumed_and_says_why(first_t, now, kw, why):
    args = {"filter": "ekf2", "params_json": "{}", **kw}
    d = ckpt.decide(_ck(), first_t, max_age_s=5, max_gap_s=5, now_wall_ns=now, **args)
    assert not d.resume and why in d.reason


def test_no_state_means_initialise():
    d = ckpt.decide(None, 0, filter="ekf2", params_json="{}", max_age_s=5, max_gap_s=5)
    assert not d.resume and d.reason == "no saved state"


def test_replayed_history_is_skipped_but_a_new_hub_session_is_not():
    ck = _ck(t_last=5_000, rx_last=900)
    t = np.array([4_000, 5_000, 6_000, 1_000])
    rx = np.array([800, 900, 950, 2_000])  # the last one: hub time restarted, received later
    assert ck.already_published(t, rx).tolist() == [True, True, False, False]
    assert ck.already_published(t, None).tolist() == [True, True, False, True]


def test_an_unreadable_or_foreign_checkpoint_file_is_reported_not_raised_through(tmp_path):
    p = ckpt.path_for(tmp_path, "demo/s01", "head")
    p.parent.mkdir(parents=True)
    p.write_bytes(b"not an npz")
    with pytest.raises(ckpt.CheckpointError, match="unreadable"):
        ckpt.load(tmp_path, "demo/s01", "head")
    assert ckpt.load(tmp_path, "demo/s01", "pelvis") is None


def test_rate_comes_from_the_median_time_step():
    assert estimate_rate_hz(np.arange(10) * 1_000_000) == pytest.approx(1000.0)
    assert estimate_rate_hz(np.array([5])) is None
    assert estimate_rate_hz(np.array([0, 16_667_000, 33_333_000, 50_000_000])) == pytest.approx(60.0, rel=1e-4)


def test_configuration_file_environment_flags_in_that_order(tmp_path):
    doc = {"fusion": {"shard": "0/3", "subjects": ["clinicA/*"], "resume_max_age_s": 30}}
    env = {"IMOCAP_FUSION_SHARD": "1/3", "IMOCAP_FUSION_STATE_DIR": str(tmp_path)}
    cfg = load_fusion_config(doc, env)
    assert cfg.shard == (1, 3) and cfg.subjects == ("clinicA/*",) and cfg.resume_max_age_s == 30
    assert cfg.state_dir == tmp_path and cfg.subscriptions() == ["mocap/clinicA/*/imu/raw", "mocap/clinicA/*/imu/*/raw"]
    cfg = load_fusion_config(doc, env, shard="2/3", state_dir="none", resume_max_age_s=1.5)
    assert cfg.shard == (2, 3) and cfg.state_dir is None and cfg.resume_max_age_s == 1.5
    assert load_fusion_config({}, {"XDG_STATE_HOME": "/x"}).state_dir.as_posix() == "/x/imocap/fusion"


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"shard": "2/2"}, "shard"),
        ({"subjects": "demo"}, "site"),
        ({"subjects": "demo/s 1"}, "person"),
        ({"filter": "vqf"}, "ekf2 or ekf1"),
    ],
)
def test_bad_settings_say_what_to_write(kw, match):
    with pytest.raises(ConfigError, match=match):
        load_fusion_config({}, {}, **kw)


def test_unknown_setting_and_bad_params_file_are_explained(tmp_path):
    with pytest.raises(ConfigError, match="unknown fusion setting"):
        load_fusion_config({"fusion": {"shards": "0/2"}}, {})
    bad = tmp_path / "p.json"
    bad.write_text(json.dumps({"no_such_param": 1}))
    with pytest.raises(ConfigError, match="params file"):
        load_fusion_config({}, {}, params=str(bad))
    for value, said in (("fast", "a finite number"), (-5, "≥ 0 Hz"), (None, "a finite number")):
        bad.write_text(json.dumps({"correction_rate_hz": value}))
        with pytest.raises(ConfigError, match=f"correction_rate_hz must be {said}"):
            load_fusion_config({}, {}, params=str(bad))
    good = tmp_path / "g.json"
    good.write_text(json.dumps({"gyro_noise": 0.01}))
    assert load_fusion_config({}, {}, params=str(good)).params.gyro_noise == 0.01
