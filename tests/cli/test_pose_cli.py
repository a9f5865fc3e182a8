"""``imocap pose run``: a segment file in, a pose file out; clear messages for bad input."""

from __future__ import annotations

import numpy as np
import pytest

from imocap.cli.main import main
from imocap.core import rotations as rot
from imocap.core.body.sites import SENSOR_NAMES
from imocap.runtime.pose_model import DEFAULT_MODEL_DIR

needs_model = pytest.mark.skipif(not (DEFAULT_MODEL_DIR / "model.onnx").is_file(), reason="no shipped pose model")


def _segments(path, T=200, sensors=SENSOR_NAMES, **extra):
    t = np.arange(T)[:, None, None] / 60.0
    q = rot.from_rotvec(0.5 * np.sin(2 * np.pi * 0.4 * t + np.arange(len(sensors) * 3).reshape(1, -1, 3)))
    np.savez(path, t_ns=np.arange(T) * 16_666_667, sensors=np.array(sensors), q_world_from_segment=q, **extra)
    return path


@needs_model
@pytest.mark.parametrize("mode", ["offline", "online"])
def test_pose_run_writes_every_frame_with_sigma(tmp_path, mode):
    src = _segments(tmp_path / "seg.npz", stale=np.zeros((200, 6), bool), sigma=np.full((200, 6), 0.02))
    out = tmp_path / "pose.npz"
    assert main(["pose", "run", "-i", str(src), "-o", str(out), "--samples", "3", "--mode", mode]) == 0
    z = np.load(out)
    assert z["t_ns"].tolist() == (np.arange(200) * 16_666_667).tolist()
    assert z["joint_rotvec"].shape == z["sigma_aleatoric"].shape == z["sigma_epistemic"].shape == (200, 24, 3)
    assert z["flags"].shape == (200,) and np.all(z["sigma_epistemic"][:, 1] > 0)
    assert np.allclose(z["sigma_aleatoric"][:, 0], 0.02)  # the root's σ is the pelvis segment's


def test_pose_run_explains_bad_input(tmp_path, capsys):
    out = str(tmp_path / "pose.npz")
    (tmp_path / "text.npz").write_text("not a zip")
    np.savez(tmp_path / "keys.npz", t_ns=np.arange(3))
    _segments(tmp_path / "five.npz", sensors=SENSOR_NAMES[:5])
    cases = {
        "text.npz": "is not an npz segment file",
        "keys.npz": "lacks sensors, q_world_from_segment",
        "missing.npz": "does not exist",
    }
    if (DEFAULT_MODEL_DIR / "model.onnx").is_file():
        cases["five.npz"] = "needs segments of the sensors pelvis"
    for name, msg in cases.items():
        assert main(["pose", "run", "-i", str(tmp_path / name), "-o", out]) == 2
        assert msg in capsys.readouterr().err
    assert main(["pose", "run", "-i", str(tmp_path / "keys.npz"), "-o", str(tmp_path / "p.txt")]) == 2
    assert "must end in .npz" in capsys.readouterr().err
