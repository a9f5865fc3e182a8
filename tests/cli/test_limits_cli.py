"""``imocap limits``: build refuses test actors; check reports valid fractions as JSON."""

from __future__ import annotations

import numpy as np

from imocap.cli.main import main
from imocap.core.limits.maps import LimitMaps
from imocap.core.motion import generate


def _split(path, names):
    poses = generate("walk", 3.0, seed=5).joint_rotvec
    np.savez(path, joint_rotvec=poses, seq_name=np.asarray(names))
    return poses


def test_build_writes_maps_that_accept_their_training_frames(tmp_path):
    poses = _split(tmp_path / "train.npz", ["procedural/walk_0"])
    assert main(["limits", "build", "--data", str(tmp_path / "train.npz"), "--out", str(tmp_path / "m.npz")]) == 0
    assert LimitMaps.load(tmp_path / "m.npz").valid_poses(poses).all()


def test_build_refuses_a_split_with_test_actors(tmp_path, capsys):
    _split(tmp_path / "train.npz", ["hdm05/bd/x", "hdm05/mm/HDM_mm_walk"])
    assert main(["limits", "build", "--data", str(tmp_path / "train.npz"), "--out", str(tmp_path / "m.npz")]) == 2
    assert "test-actor" in capsys.readouterr().err
    assert not (tmp_path / "m.npz").exists()
