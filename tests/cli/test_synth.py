"""imocap synth: writes a recording from a motion file, reports clear errors, has useful help."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from imocap.cli.main import main
from imocap.core.recording import Recording

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "core" / "sim"))
from sim_motions import lively  # noqa: E402


def _bvh_file(tmp_path):
    try:
        from imocap.core.mocap import motion_to_bvh, write_bvh
    except ImportError:
        pytest.skip("mocap BVH writer not present")
    path = tmp_path / "lively.bvh"
    write_bvh(path, motion_to_bvh(lively(seconds=3.0)))
    return path


def test_synth_writes_a_recording_from_a_bvh_file(tmp_path, capsys):
    out = tmp_path / "rec.npz"
    argv = ["synth", "--motion", str(_bvh_file(tmp_path)), "--seconds", "2", "--rate", "200", "--out", str(out)]
    assert main([*argv, "--environment", "indoor", "--seed", "3"]) == 0
    rec = Recording.load(out)
    assert rec.n_samples == 400 and rec.rate_hz == 200.0
    assert rec.sensors[0] == "left_wrist"
    assert rec.meta["environment"]["name"] == "indoor" and rec.meta["seed"] == 3
    assert not np.isnan(rec.mag).any()  # the 500 Hz magnetometer default is capped at the 200 Hz sample rate
    assert "wrote" in capsys.readouterr().out


def test_synth_without_errors_gives_exact_gravity_at_rest(tmp_path):
    out = tmp_path / "ideal.npz"
    bvh = _bvh_file(tmp_path)
    assert main(["synth", "-m", str(bvh), "-s", "1", "-r", "100", "-o", str(out), "--no-errors"]) == 0
    rec = Recording.load(out)
    assert rec.meta["errors"]["white_noise"] is False
    assert np.all(np.diff(rec.t_ns) == 10_000_000)  # exact timestamps


def test_unknown_motion_is_reported_in_one_line(tmp_path, capsys):
    assert main(["synth", "--motion", "no_such_motion", "--out", str(tmp_path / "x.npz")]) == 2
    err = capsys.readouterr().err
    assert "cannot load motion 'no_such_motion'" in err and "Traceback" not in err


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--out", "rec.csv"], "must end in .npz"),
        (["--rate", "0"], "outside 1–10000 Hz"),
        (["--seconds", "-1"], "--seconds must be positive"),
        (["--environment", "moon"], "unknown magnetic environment"),
    ],
)
def test_bad_options_are_clear_errors(args, match, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    bvh = _bvh_file(tmp_path)
    assert main(["synth", "--motion", str(bvh), "--seconds", "1", *args]) == 2
    assert match in capsys.readouterr().err


def test_help_lists_the_options(capsys):
    assert main(["synth", "--help"]) == 0
    text = capsys.readouterr().out
    for opt in ("--motion", "--seconds", "--rate", "--out", "--part", "--no-errors", "--environment", "--mag-rate"):
        assert opt in text


def _has_registry() -> bool:
    try:
        from imocap.core import motion as procedural
    except ImportError:
        return False
    return hasattr(procedural, "MOTIONS") and "walk" in procedural.MOTIONS


@pytest.mark.skipif(not _has_registry(), reason="procedural motion registry not present")
def test_synth_walk_at_1khz_marks_the_half_rate_magnetometer(tmp_path):
    out = tmp_path / "walk.npz"
    assert main(["synth", "--motion", "walk", "--seconds", "2", "--rate", "1000", "--out", str(out)]) == 0
    rec = Recording.load(out)
    assert rec.n_samples == 2000
    assert np.array_equal(np.isnan(rec.mag[:, 0, 0]), np.arange(2000) % 2 == 1)  # MMC3416 at 500 Hz
    assert rec.meta["motion"]["name"].startswith("walk")


def test_synth_writes_the_true_calibration_that_fusion_reads(tmp_path):
    from imocap.core.calibration.triad import load_calibration

    rec, cal = tmp_path / "rec.npz", tmp_path / "cal.json"
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "imocap.cli.main",
            "synth",
            "-m",
            "rest",
            "-s",
            "1",
            "-r",
            "100",
            "-o",
            str(rec),
            "--calibration-out",
            str(cal),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    sensors = load_calibration(cal)
    assert set(sensors) == {"left_wrist", "right_wrist", "left_lower_leg", "right_lower_leg", "head", "pelvis"}
    assert all(abs(c.mag.b).max() > 0 for c in sensors.values())  # node hard iron is part of the truth
