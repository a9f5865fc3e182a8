"""``imocap calibrate``: simulate → run writes a calibration file that ingest/fusion's reader loads; a recording
without a protocol step stops with what to record and writes nothing."""

from __future__ import annotations

import json

import numpy as np

from imocap.cli.main import main
from imocap.core.calibration.triad import load_calibration


def _simulate(tmp_path, name, *extra):
    args = ["calibrate", "simulate", "--sensors", "2", "--seed", "4", "--out", str(tmp_path / name), "--quick", *extra]
    assert main(args) == 0


def test_run_writes_a_file_that_the_calibration_reader_loads(tmp_path):
    _simulate(tmp_path, "board.npz", "--truth", str(tmp_path / "truth.json"))
    out, report = tmp_path / "cal.json", tmp_path / "report"
    args = ["calibrate", "run", "--recording", str(tmp_path / "board.npz"), "--out", str(out), "--learners", "2"]
    assert main([*args, "--report", str(report)]) == 0
    cal, truth = load_calibration(out), load_calibration(tmp_path / "truth.json")
    assert set(cal) == set(truth) == {"board_0", "board_1"}
    for name in cal:  # the estimate is in the gauge frame: compare the rotation-free gyro norm scale
        assert (
            np.abs(
                np.linalg.svd(cal[name].gyr.S, compute_uv=False) - np.linalg.svd(truth[name].gyr.S, compute_uv=False)
            ).max()
            < 2e-3
        )
        assert np.abs(cal[name].acc.b - truth[name].acc.b).max() < 0.01
        assert cal[name].acc.sigma is not None
    doc = json.loads(out.read_text())
    assert doc["provenance"]["method"] == "weak" and doc["provenance"]["software_version"]
    assert len(doc["sensors"]["board_0"]["mag"]["sigma_dynamic"]) == 3
    numbers = json.loads((report / "report.json").read_text())
    assert numbers["norm_mad"]["static"]["calibrated"]["acc"] < numbers["norm_mad"]["static"]["raw"]["acc"]
    assert (report / "report.png").stat().st_size > 10_000


def test_a_missing_free_fall_is_named_and_nothing_is_written(tmp_path, capsys):
    _simulate(tmp_path, "nofall.npz", "--without", "fall")
    out = tmp_path / "cal.json"
    assert main(["calibrate", "run", "--recording", str(tmp_path / "nofall.npz"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "protocol #2 (free fall)" in err and "Nothing was written" in err
    assert not out.exists()


def test_an_unknown_method_and_a_missing_file_get_one_line(tmp_path, capsys):
    assert main(["calibrate", "run", "--recording", str(tmp_path / "x.npz"), "--out", str(tmp_path / "c.json")]) == 2
    assert "no file at" in capsys.readouterr().err
    args = ["calibrate", "run", "--recording", "x.npz", "--out", "c.json", "--method", "magic"]
    assert main(args) == 2
    assert "unknown --method 'magic'" in capsys.readouterr().err
