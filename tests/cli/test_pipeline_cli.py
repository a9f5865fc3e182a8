"""``imocap pipeline run``, ``imocap plot pose`` and ``imocap bench pose``: files in and out, clear errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from imocap.cli.main import main
from imocap.runtime.pose_model import DEFAULT_MODEL_DIR

needs_model = pytest.mark.skipif(not (DEFAULT_MODEL_DIR / "model.onnx").is_file(), reason="no shipped pose model")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    from imocap.core.motion import session
    from imocap.core.sim.pipeline import synthesize_recording

    d = tmp_path_factory.mktemp("pipeline")
    m = session([("i_pose", 3.0), ("walk", 2.0)], rate_hz=60.0, seed=3)
    rec = synthesize_recording(m, None, 100.0, seed=3)
    rec.save(d / "rec.npz")
    np.savez(
        d / "ori.npz", t_ns=rec.t_ns, sensors=np.array(rec.sensors), q_world_from_sensor=rec.q_world_from_sensor,
        truth_joint_rotvec=rec.extras["truth_joint_rotvec"],
    )  # fmt: skip
    return d, rec


@needs_model
def test_pipeline_run_writes_a_pose_frame_per_60hz_frame_and_scores_truth(files, capsys):
    d, rec = files
    out = d / "pose.npz"
    assert main(["pipeline", "run", "-i", str(d / "rec.npz"), "-o", str(out), "-M", "2"]) == 0
    text = capsys.readouterr().out
    assert "raw → fusion → anatomy" in text and "MPJAE (deg): distal" in text and "Spearman" in text
    z = np.load(out)
    T = len(z["t_ns"])
    assert abs(T - (rec.t_ns[-1] - rec.t_ns[0]) * 1e-9 * 60) <= 1.5
    assert z["joint_rotvec"].shape == z["sigma_aleatoric"].shape == z["truth_joint_rotvec"].shape == (T, 24, 3)
    assert np.isfinite(z["sigma_aleatoric"]).all() and np.isfinite(z["sigma_epistemic"]).all()
    assert int(z["calibration_end_ns"]) > rec.t_ns[0]

    png = d / "pose.png"
    assert main(["plot", "pose", str(out), "-o", str(png), "--frames", "3"]) == 0
    assert png.stat().st_size > 10_000


@needs_model
def test_pipeline_run_on_orientations_skips_fusion(files, capsys):
    d, _ = files
    assert main(["pipeline", "run", "-i", str(d / "ori.npz"), "-o", str(d / "p2.npz"), "-M", "1"]) == 0
    assert "orientations → anatomy" in capsys.readouterr().out


def test_pipeline_run_explains_bad_input(files, tmp_path, capsys):
    d, _ = files
    out = str(tmp_path / "pose.npz")
    (tmp_path / "text.npz").write_text("not a zip")
    np.savez(tmp_path / "keys.npz", t_ns=np.arange(3))
    rec = str(d / "rec.npz")
    cases = [
        (["-i", str(tmp_path / "missing.npz"), "-o", out], "does not exist"),
        (["-i", str(tmp_path / "text.npz"), "-o", out], "is not an npz recording"),
        (["-i", str(tmp_path / "keys.npz"), "-o", out], "neither a raw recording"),
        (["-i", rec, "-o", str(tmp_path / "pose.txt")], "must end in .npz"),
        (["-i", rec, "-o", out, "--method", "dynamic"], "choose static or functional"),
        (["-i", rec, "-o", out, "--method", "functional"], "needs --windows"),
        (["-i", rec, "-o", out, "--calibration-window", "3:1"], "END must be after START"),
        (["-i", rec, "-o", out, "--mode", "live"], "choose offline or online"),
        (["-i", rec, "-o", out, "--model", str(tmp_path)], "no model.json"),
    ]
    for args, msg in cases:
        assert main(["pipeline", "run", *args]) == 2, args
        assert msg in capsys.readouterr().err, args


def test_plot_pose_explains_bad_input(tmp_path, capsys):
    np.savez(tmp_path / "seg.npz", t_ns=np.arange(3))
    for name, msg in (("none.npz", "does not exist"), ("seg.npz", "is not a pose file")):
        assert main(["plot", "pose", str(tmp_path / name), "-o", str(tmp_path / "x.png")]) == 2
        assert msg in capsys.readouterr().err


def test_bench_pose_explains_bad_options(tmp_path, capsys):
    cases = [
        (["--window", "130"], "PAST:FUTURE"),
        (["--window", "a:b"], "PAST:FUTURE"),
        (["--mapping", "m.json"], "applies to --data"),
        (["--data", str(tmp_path)], "no .amc/.bvh"),
        (["--data", str(tmp_path / "nope")], "is not a folder"),
        (["--samples", "0"], "must be ≥ 1"),
    ]
    if (DEFAULT_MODEL_DIR / "model.onnx").is_file():
        cases += [
            (["--rate", "25"], "60 divided by a whole number"),
            (["--mode", "live"], "choose segments or pipeline"),
        ]
    for args, msg in cases:
        assert main(["bench", "pose", "--no-speed", *args]) == 2, args
        assert msg in capsys.readouterr().err, args


@needs_model
def test_bench_pose_on_a_folder_of_bvh_writes_the_json_keys(tmp_path, capsys):
    from imocap.core.mocap.bvh import motion_to_bvh, write_bvh
    from imocap.core.motion import generate

    data = tmp_path / "data"
    data.mkdir()
    write_bvh(data / "walk.bvh", motion_to_bvh(generate("walk", 3.0, rate_hz=60.0, seed=1)))
    out = tmp_path / "r.json"
    args = ["bench", "pose", "--data", str(data), "--no-speed", "-M", "2", "--rate", "30", "--json", str(out)]
    assert main([*args, "--train-data", str(tmp_path / "none.npz")]) == 0
    r = json.loads(out.read_text())
    for k in ("distal", "tracking", "other"):
        assert r["mpjae_deg"][k] > 0
    assert 0 <= r["sigma"]["within_1sigma"] <= 1 and -1 <= r["sigma"]["spearman"] <= 1
    assert {"sip_err_deg", "ang_err_deg", "jitter_m_s3"} <= set(r["transpose"])
    assert r["rate_hz"] == 30 and r["frames"] == 90 and "zero_pose" in r["baselines"]
    assert "| zero pose |" in capsys.readouterr().out
