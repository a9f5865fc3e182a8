"""Pose service settings and the flag values the core and the schema share."""

from __future__ import annotations

import pytest

from imocap.bus.config import ConfigError
from imocap.bus.proto_gen import pose_pb2
from imocap.core.pose.online import PoseFlag
from services.pose.config import load_pose_config


def test_core_flags_are_the_schema_flags():
    for f in PoseFlag:
        if f.name != "NONE":
            assert pose_pb2.PoseFlag.Value(f"POSE_FLAG_{f.name}") == int(f)
    assert len(pose_pb2.PoseFlag.keys()) == len(PoseFlag.__members__)


def test_defaults_flags_and_environment_layer():
    c = load_pose_config(env={})
    assert (c.window.past, c.window.future, c.window.hop, c.window.samples) == (130, 30, 5, 8)
    assert c.shard == (0, 1) and c.subscriptions() == ["mocap/*/*/segments"]
    c = load_pose_config({"pose": {"hop": 2, "samples": 4}}, env={"IMOCAP_POSE_HOP": "3"}, samples=16)
    assert c.window.hop == 3 and c.window.samples == 16
    c = load_pose_config(env={}, shard="1/2", subjects="clinicA/*")
    assert c.shard == (1, 2) and c.subscriptions() == ["mocap/clinicA/*/segments"]


@pytest.mark.parametrize(
    "doc, flags, match",
    [
        ({"pose": {"hopp": 3}}, {}, "unknown pose setting"),
        ({}, {"shard": "2/2"}, "0 ≤ i < n"),
        ({}, {"hop": 0}, "pose.hop must be ≥ 1"),
        ({"pose": {"samples": 2.5}}, {}, "pose.samples must be a whole number"),
        ({}, {"subjects": "a/b/c"}, "subject pattern"),
    ],
)
def test_bad_settings_say_what_to_fix(doc, flags, match):
    with pytest.raises(ConfigError, match=match):
        load_pose_config(doc, env={}, **flags)


def test_shards_split_subjects_and_cover_them_once():
    reps = [load_pose_config(env={}, shard=f"{i}/3") for i in range(3)]
    subjects = [f"site/p{i}" for i in range(60)]
    owners = [[r.owns(s) for r in reps].count(True) for s in subjects]
    assert owners == [1] * 60
    assert all(any(r.owns(s) for s in subjects) for r in reps)
