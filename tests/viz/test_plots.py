import numpy as np
import pytest

from imocap.core.body.joints import JOINT_INDEX
from imocap.core.body.motion import Motion
from imocap.core.body.skeleton import pelvis_height, rest_offsets
from imocap.core.recording import Recording
from imocap.viz import plots

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture
def arm_swing() -> Motion:
    t = np.arange(120) / 60.0
    rv = np.zeros((120, 24, 3))
    rv[:, JOINT_INDEX["left_shoulder"], 2] = -1.2 + 0.5 * np.sin(2 * np.pi * t)
    root = np.tile([0.0, pelvis_height(), 0.0], (120, 1))
    return Motion("arm_swing", 60.0, rv, root, rest_offsets())


def _png_size(path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def test_skeleton_frames_png_has_one_panel_width_per_frame(tmp_path, arm_swing):
    w4, _ = _png_size(plots.plot_skeleton_frames(arm_swing, tmp_path / "a.png", n_frames=4))
    w2, _ = _png_size(plots.plot_skeleton_frames(arm_swing, tmp_path / "b.png", n_frames=2))
    assert w4 == pytest.approx(2 * w2, rel=0.01)


def test_joint_angles_and_imu_pngs_are_written(tmp_path, arm_swing):
    _png_size(plots.plot_joint_angles(arm_swing, tmp_path / "angles.png"))
    T, S = 50, 2
    mag = np.full((T, S, 3), 20.0)
    mag[1::2] = np.nan  # magnetometer at half rate
    rec = Recording(np.arange(T) * 10_000_000, ["a", "b"], np.zeros((T, S, 3)), np.zeros((T, S, 3)), mag, 100.0)
    _png_size(plots.plot_imu(rec, tmp_path / "imu.png"))
