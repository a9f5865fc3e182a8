"""Exports of recorded poses: named columns with units that read back, OpenSim angles that mean what they say."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from imocap.core.body.joints import JOINT_INDEX
from imocap.core.mocap.bvh import read_bvh
from imocap.core.store.export import ExportError, mot_angles, pose_motion, write_mot, write_pose_bvh, write_pose_csv

T = 12
T_NS = 5_000_000_000 + np.arange(T, dtype=np.int64) * 16_666_667


def poses(seed: int = 0):
    rng = np.random.default_rng(seed)
    return rng.normal(0, 0.3, (T, 24, 3)), np.full((T, 24, 3), 0.03), np.full((T, 24, 3), 0.04)


def test_pose_csv_has_a_named_column_per_angle_and_its_total_sigma(tmp_path):
    rv, sa, se = poses()
    p = tmp_path / "pose.csv"
    assert write_pose_csv(p, T_NS, rv, sa, se) == T
    rows = list(csv.DictReader(open(p)))
    assert len(rows) == T
    assert float(rows[3]["t_s"]) == pytest.approx(T_NS[3] / 1e9, abs=1e-6)
    assert float(rows[3]["left_knee_rx_rad"]) == pytest.approx(rv[3, JOINT_INDEX["left_knee"], 0], rel=1e-5)
    # law of total variance: sqrt(0.03² + 0.04²) = 0.05
    assert float(rows[3]["left_knee_rx_sigma_rad"]) == pytest.approx(0.05, rel=1e-5)
    assert float(rows[3]["left_knee_rx_sigma_epistemic_rad"]) == pytest.approx(0.04)


def test_pose_csv_leaves_unknown_sigma_empty(tmp_path):
    rv, _, _ = poses()
    p = tmp_path / "pose.csv"
    write_pose_csv(p, T_NS, rv)
    row = next(csv.DictReader(open(p)))
    assert row["head_ry_sigma_rad"] == ""


def test_mot_single_axis_rotations_read_as_opensim_coordinates():
    rv = np.zeros((1, 24, 3))
    rv[0, JOINT_INDEX["right_knee"]] = [np.radians(30), 0, 0]  # shank swings back: knee bent 30°
    rv[0, JOINT_INDEX["right_hip"]] = [-np.radians(20), 0, 0]  # thigh swings forward: hip flexed 20°
    rv[0, JOINT_INDEX["left_hip"]] = [0, 0, -np.radians(10)]  # left foot toward the midline: adducted
    a = mot_angles(rv)
    assert a["knee_angle_r"][0] == pytest.approx(30)
    assert a["hip_flexion_r"][0] == pytest.approx(20)
    assert a["hip_adduction_l"][0] == pytest.approx(10)
    assert a["hip_adduction_r"][0] == pytest.approx(0, abs=1e-9)


def test_mot_file_has_the_opensim_header(tmp_path):
    rv, _, _ = poses()
    p = tmp_path / "a.mot"
    write_mot(p, T_NS, rv, name="trial")
    lines = p.read_text().splitlines()
    assert lines[:6] == [
        "trial",
        "version=1",
        f"nRows={T}",
        f"nColumns={len(mot_angles(rv)) + 1}",
        "inDegrees=yes",
        "endheader",
    ]
    assert lines[6].split("\t")[0] == "time" and float(lines[8].split("\t")[0]) == pytest.approx(1 / 60, abs=1e-6)


def test_bvh_export_reads_back_with_the_frame_rate_of_the_poses(tmp_path):
    rv, _, _ = poses()
    p = tmp_path / "a.bvh"
    assert write_pose_bvh(p, pose_motion("a", T_NS, rv)) == T
    b = read_bvh(p)
    assert b.n_frames == T and b.rate_hz == pytest.approx(60.0, rel=1e-3)


def test_no_frames_is_an_error_that_says_so():
    with pytest.raises(ExportError, match="no pose frames"):
        pose_motion("empty", np.zeros(0, np.int64), np.zeros((0, 24, 3)))
