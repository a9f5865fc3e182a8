"""The whole chain on a short synthetic recording: one pose frame per 60 Hz frame, finite σ, truth on the grid."""

from __future__ import annotations

import numpy as np
import pytest
from pose_helpers import fake_estimate

from imocap.core.anatomy.calibration import CalibrationRejected
from imocap.core.pipeline import PipelineParams, run_pipeline, truth_on_grid
from imocap.core.pose.online import WindowParams


@pytest.fixture(scope="module")
def recording():
    from imocap.core.motion import session
    from imocap.core.sim.pipeline import synthesize_recording

    m = session([("i_pose", 3.0), ("walk", 2.0)], rate_hz=60.0, seed=2)
    return synthesize_recording(m, None, 100.0, seed=2)


def _check_grid(res, rec):
    fr = res.pose
    span_s = (rec.t_ns[-1] - rec.t_ns[0]) * 1e-9
    assert len(fr) == len(res.anatomy.block.t_ns)
    assert abs(len(fr) - span_s * 60.0) <= 1.5  # one frame per 60 Hz grid step over the recording
    assert np.all(np.abs(np.diff(fr.t_ns) - 1e9 / 60) <= 1)
    sa, se = fr.sigmas()
    assert fr.joint_rotvec().shape == sa.shape == (len(fr), 24, 3)
    assert np.isfinite(fr.joint_rotvec()).all() and np.isfinite(sa).all() and np.isfinite(se).all()


def test_raw_recording_gives_one_pose_frame_per_60hz_frame_with_finite_sigma(recording):
    res = run_pipeline(fake_estimate, PipelineParams(), recording=recording)
    assert res.fusion is not None and res.fusion.q_world_from_sensor.shape == (recording.n_samples, 6, 4)
    _check_grid(res, recording)
    # the I-pose (0–3 s) is where the calibration window was found
    t0 = recording.t_ns[0]
    assert (res.calibration_end_ns - t0) * 1e-9 <= 3.05


def test_orientation_recording_skips_fusion_and_online_mode_matches_frame_count(recording):
    params = PipelineParams(mode="online", window=WindowParams(past=40, future=10, hop=5, samples=1))
    res = run_pipeline(
        fake_estimate, params, t_ns=recording.t_ns, sensors=recording.sensors,
        q_world_from_sensor=recording.q_world_from_sensor,
    )  # fmt: skip
    assert res.fusion is None
    _check_grid(res, recording)


def test_recording_without_a_still_i_pose_is_rejected(recording):
    rng = np.random.default_rng(0)
    q = recording.q_world_from_sensor
    from imocap.core import rotations as rot

    shaken = rot.mul(q, rot.from_rotvec(rng.normal(0, 0.3, (*q.shape[:2], 3))))
    with pytest.raises(CalibrationRejected, match="still"):
        run_pipeline(fake_estimate, t_ns=recording.t_ns, sensors=recording.sensors, q_world_from_sensor=shaken)


def test_truth_on_grid_reproduces_the_truth_at_sample_times(recording):
    y = recording.extras["truth_joint_rotvec"]
    g = truth_on_grid(recording.t_ns, y, recording.t_ns[5:50])
    assert np.allclose(g, y[5:50], atol=1e-5)
