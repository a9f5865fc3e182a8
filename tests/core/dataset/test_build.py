import json

import numpy as np
import pytest

from imocap.core import rotations as rot
from imocap.core.body.motion import Q_ENU_FROM_SMPL, Motion
from imocap.core.body.skeleton import pelvis_height, rest_offsets
from imocap.core.dataset.build import BuildConfig, build, sensor_orientations, time_warp
from imocap.core.mocap.datasets import mocap_dir

needs_data = pytest.mark.skipif(not (mocap_dir() / "MANIFEST.tsv").exists(), reason="shared mocap data absent")


def _spin(T=120) -> Motion:
    rv = np.zeros((T, 24, 3))
    rv[:, 0, 1] = np.linspace(0, 2.0, T)  # pelvis turns about vertical
    return Motion("spin", 60.0, rv, np.tile([0, pelvis_height(), 0], (T, 1)), rest_offsets())


def test_pelvis_sensor_orientation_is_root_rotation_in_enu():
    m = _spin()
    q = sensor_orientations(m)
    expect = rot.mul(Q_ENU_FROM_SMPL, rot.from_rotvec(m.joint_rotvec[:, 0]))
    assert np.allclose(rot.angle_between(q[:, 5], expect), 0, atol=1e-9)


def test_time_warp_changes_duration_by_the_speed_factor():
    m = _spin(240)
    assert time_warp(m, 2.0).n_frames == pytest.approx(120, abs=1)
    assert time_warp(m, 0.5).n_frames == pytest.approx(480, abs=2)


@needs_data
def test_build_is_deterministic_and_keeps_test_unaugmented(tmp_path):
    cfg = BuildConfig(limit=1, procedural_minutes={}, variants=1)
    m1 = build(tmp_path / "a", cfg, splits=("val", "test"))
    build(tmp_path / "b", cfg, splits=("val", "test"))
    a, b = np.load(tmp_path / "a" / "val.npz"), np.load(tmp_path / "b" / "val.npz")
    assert np.array_equal(a["q_world_from_sensor_aug"], b["q_world_from_sensor_aug"])
    assert m1["splits"]["val"]["sequences"] == 2  # original + one variant
    assert m1["splits"]["test"]["sequences"] == 1  # test clips are never motion-augmented
    manifest = json.loads((tmp_path / "a" / "manifest.json").read_text())
    assert manifest["splits"]["test"]["minutes"] > 0
    assert "hdm05" in manifest["splits"]["test"]["licences"]
    t = np.load(tmp_path / "a" / "test.npz")
    assert t["joint_rotvec"].shape[0] == t["seq_len"].sum()


def test_build_without_shared_data_uses_procedural_motion(tmp_path, monkeypatch):
    monkeypatch.setenv("IMOCAP_DATA", str(tmp_path / "no-data-here"))
    cfg = BuildConfig(procedural_minutes={"train": 0.2}, procedural_chunk_s=6.0)
    manifest = build(tmp_path / "out", cfg, splits=("train",))
    assert manifest["real_data"] is False
    entry = manifest["splits"]["train"]
    assert entry["sequences"] == 2  # 0.2 min in 6 s sessions
    assert entry["minutes"] == pytest.approx(0.2, rel=0.02)
    d = np.load(tmp_path / "out" / "train.npz")
    assert np.isfinite(d["q_world_from_sensor_aug"]).all()
