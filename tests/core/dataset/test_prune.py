"""--prune-invalid: sequences are cut at frames with implausible joints; counts per source."""

from __future__ import annotations

import numpy as np
import pytest

from imocap.core.body.joints import JOINT_INDEX
from imocap.core.dataset.build import BuildConfig, build, make_sequence
from imocap.core.dataset.prune import nets_judge, prune_sequences, valid_runs
from imocap.core.motion import generate


def test_valid_runs_keep_only_long_enough_runs():
    v = np.array([1, 1, 1, 0, 1, 0, 0, 1, 1, 1, 1], bool)
    assert valid_runs(v, 3) == [(0, 3), (7, 11)]
    assert valid_runs(np.ones(5, bool), 3) == [(0, 5)]
    assert valid_runs(np.zeros(5, bool), 1) == []


def test_a_sequence_is_cut_around_impossible_knees_and_counted():
    m = generate("walk", 6.0, seed=8)
    m.joint_rotvec[150:170, JOINT_INDEX["left_knee"]] = [0.0, 0.0, 3.0]  # knee twisted by 172°
    seq = make_sequence(m, BuildConfig(), "walk", "procedural", "Apache-2.0")
    kept, counts = prune_sequences([seq], nets_judge(), min_frames=60)
    assert [s.motion.n_frames for s in kept] == [150, 190]
    assert [s.motion.name for s in kept] == ["walk#0", "walk#1"]
    assert kept[1].q_aug.shape[0] == 190
    np.testing.assert_array_equal(kept[1].motion.joint_rotvec, m.joint_rotvec[170:])
    assert counts == {"procedural": {"frames": 360, "invalid_frames": 20, "dropped_frames": 20}}


def test_build_with_prune_invalid_writes_the_counts(tmp_path, monkeypatch):
    monkeypatch.setenv("IMOCAP_DATA", str(tmp_path / "no-data-here"))
    cfg = BuildConfig(procedural_minutes={"train": 0.1}, procedural_chunk_s=6.0, prune_invalid=True)
    entry = build(tmp_path / "out", cfg, splits=("train",))["splits"]["train"]
    c = entry["pruned"]["procedural"]
    assert c["frames"] == 360 and 0 <= c["dropped_frames"] <= 360
    assert entry["minutes"] == pytest.approx((360 - c["dropped_frames"]) / 3600)
