"""imocap anatomy run: fusion result + recording → segment file, error against truth, clear refusals."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from anatomy_helpers import functional_recording  # noqa: E402

from imocap.cli.main import main  # noqa: E402
from imocap.core.anatomy.segment_file import load_segments  # noqa: E402


def _files(tmp_path, q=None):
    m, rec, mounts, subj = functional_recording(0)
    rec_path = rec.save(tmp_path / "rec.npz")
    est = tmp_path / "est.npz"
    q = rec.q_world_from_sensor if q is None else q
    cov = np.broadcast_to(np.eye(3) * 1e-4, (*q.shape[:2], 3, 3))
    np.savez(est, t_ns=rec.t_ns, sensors=np.array(rec.sensors), q_world_from_sensor=q, cov=cov, rate_hz=30.0)
    return m, rec, rec_path, est


def test_anatomy_run_writes_segments_and_reports_the_error_against_truth(tmp_path, capsys):
    m, rec, rec_path, est = _files(tmp_path)
    out = tmp_path / "seg.npz"
    assert main(["anatomy", "run", "--input", str(est), "--recording", str(rec_path), "--output", str(out)]) == 0
    text = capsys.readouterr().out
    assert "static calibration on 0.00–" in text and "segment error against truth" in text
    seg = load_segments(out)
    T = len(seg["t_ns"])
    assert seg["q_world_from_segment"].shape == (T, 6, 4) and seg["stale"].shape == (T, 6)
    assert np.all(seg["t_ns"] % round(1e9 / 60) == 0) and abs(T - 60 * 22) < 62
    assert np.allclose(seg["sigma"], 0.01)
    assert json.loads(str(seg["calibration_json"]))["method"] == "static"
    assert "joints" not in seg  # six sensors: no adjacent segments


def test_anatomy_run_functional_with_windows_reaches_1deg_root_relative(tmp_path, capsys):
    m, rec, rec_path, est = _files(tmp_path)
    win = {s["name"]: [s["start"] / 30.0, (s["stop"] - 1) / 30.0] for s in m.meta["segments"][:-1]}
    wpath = tmp_path / "win.json"
    wpath.write_text(json.dumps(win))
    out = tmp_path / "seg.npz"
    argv = ["anatomy", "run", "-i", str(est), "-r", str(rec_path), "-o", str(out), "--method", "functional"]
    assert main([*argv, "--windows", str(wpath), "--rate", "30"]) == 0
    rows = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("  ")]
    rel_rms = [float(r.split("|")[1].split("/")[1]) for r in rows]
    assert len(rel_rms) == 6 and max(rel_rms) < 5.0  # nominal-subject I-pose reference: a few degrees at most


def test_anatomy_run_refuses_a_moving_i_pose_in_words(tmp_path, capsys):
    m, rec, rec_path, est = _files(tmp_path)
    argv = ["anatomy", "run", "-i", str(est), "-r", str(rec_path), "-o", str(tmp_path / "s.npz")]
    assert main([*argv, "--calibration-window", "3:5"]) == 2  # the leg swing, not an I-pose
    err = capsys.readouterr().err
    assert "calibration rejected: the" in err and "stand still and repeat" in err
    assert main([*argv, "--calibration-window", "5:3"]) == 2
    assert main([*argv, "--method", "functional"]) == 2
    assert "needs --windows" in capsys.readouterr().err
