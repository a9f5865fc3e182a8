"""``imocap limits``: build refuses test actors; check reports valid fractions as JSON."""

from __future__ import annotations

import numpy as np
import pytest

from imocap.cli.main import main
from imocap.core.limits.maps import DEFAULT_TOLERANCE_DEG, LimitMaps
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


def _bvh_folder(tmp_path):
    from imocap.core.mocap.bvh import motion_to_bvh, write_bvh

    folder = tmp_path / "mocap"
    folder.mkdir()
    write_bvh(folder / "walk.bvh", motion_to_bvh(generate("walk", 4.0, seed=7)))
    (folder / "notes.txt").write_text("not mocap")
    return folder


def test_check_reports_a_normal_walk_valid_and_corrupted_joints_invalid(tmp_path):
    import json

    folder = _bvh_folder(tmp_path)
    assert main(["limits", "check", "--data", str(folder), "--json", str(tmp_path / "ok.json")]) == 0
    ok = json.loads((tmp_path / "ok.json").read_text())
    assert ok["files"] == 1 and ok["frames"] == 240 and ok["tolerance_deg"] == DEFAULT_TOLERANCE_DEG
    assert ok["joints"]["left_knee"]["valid_fraction_map"] == 1.0
    assert ok["all"]["valid_fraction_map"] > 0.99
    assert set(ok["all"]) >= {"valid_fraction_net", "frames_all_joints_valid"}  # the shipped discriminators
    assert ok["joints"]["left_knee"]["valid_fraction_net"] > 0.9
    args = ["limits", "check", "--data", str(folder), "--json", str(tmp_path / "bad.json"), "--corrupt-deg", "90"]
    assert main(args) == 0
    bad = json.loads((tmp_path / "bad.json").read_text())
    assert bad["joints"]["left_knee"]["valid_fraction_map"] < 0.2


def test_check_explains_a_folder_without_mocap(tmp_path, capsys):
    assert main(["limits", "check", "--data", str(tmp_path), "--json", str(tmp_path / "r.json")]) == 2
    assert "no .amc or .bvh files" in capsys.readouterr().err


def test_report_gives_named_ranges_and_flags_a_hyperextended_knee(tmp_path):
    import json

    from imocap.core.body.joints import JOINT_INDEX

    poses = generate("walk", 3.0, seed=9).joint_rotvec.copy()
    poses[:18, JOINT_INDEX["left_knee"]] = [np.radians(-30.0), 0.0, 0.0]  # 10 % of the frames
    np.savez(tmp_path / "pose.npz", joint_rotvec=poses)
    out, png = tmp_path / "rom.json", tmp_path / "rom.png"
    assert main(["limits", "report", "--input", str(tmp_path / "pose.npz"), "--json", str(out), "--png", str(png)]) == 0
    rom = json.loads(out.read_text())["joints"]
    knee = rom["left_knee"]
    assert knee["flexion_extension"][0] == pytest.approx(-30.0, abs=1e-6)
    assert knee["fraction_outside_normal_range"] == pytest.approx(0.1)
    assert rom["right_knee"]["fraction_outside_normal_range"] == 0.0
    assert set(rom["left_shoulder"]) >= {"horizontal_flexion_extension", "elevation_depression", "axial_rotation"}
    assert png.stat().st_size > 10_000
