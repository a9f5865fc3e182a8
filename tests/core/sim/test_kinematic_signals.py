"""Ideal synthetic signals obey rigid-body physics: gravity at rest, gyro integrates to the truth, a = p̈."""

import numpy as np
import pytest
from sim_motions import lively, spinning_pelvis, static_pose, swinging_forearm

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_INDEX
from imocap.core.body.kinematics import forward_kinematics, motion_kinematics
from imocap.core.body.sites import DEFAULT_SITES, sensor_poses, site_by_name
from imocap.core.sim import ErrorConfig, synthesize_recording
from imocap.core.sim.parts import get_part

G = 9.81


def _ideal(motion, seconds, rate_hz, **kw):
    return synthesize_recording(motion, seconds, rate_hz, errors=False, **kw)


def test_static_accelerometer_reads_gravity_exactly_without_errors():
    rec = _ideal(static_pose(), 2.0, 100.0)
    assert np.abs(np.linalg.norm(rec.acc, axis=-1) - G).max() < 1e-9
    up = rot.rotate(rec.q_world_from_sensor, rec.acc)  # specific force at rest points up in ENU
    assert np.abs(up - [0, 0, G]).max() < 1e-9
    assert np.abs(rec.gyr).max() < 1e-12


def test_static_accelerometer_reads_gravity_within_the_noise():
    # Ideal sensors plus white noise and quantisation: |a| scatters about g by the noise σ only.
    cfg = ErrorConfig.none().but(white_noise=True, quantisation=True)
    rec = synthesize_recording(static_pose(seconds=5.0), 5.0, 1000.0, errors=cfg)
    sigma = get_part("icm20602").acc.noise_sigma(1000.0)  # 100 µg/√Hz · √500 ≈ 0.022 m/s²
    norm = np.linalg.norm(rec.acc, axis=-1)
    n = norm.size
    assert abs(norm.mean() - G) < 4 * sigma / np.sqrt(n) + 1e-4  # bias of |·| is σ²/g ≈ 5e-5 m/s²
    assert 0.9 * sigma < norm.std() < 1.1 * sigma  # only the noise along g moves the norm


def test_gyro_integration_reproduces_orientation_over_10s_at_1khz():
    rec = _ideal(lively(), 10.0, 1000.0)
    q_true = rec.q_world_from_sensor
    w0, w1 = rec.gyr[:-1], rec.gyr[1:]
    dt = 1e-3
    # Second-order strapdown step: trapezoidal rate plus the coning term.
    dtheta = 0.5 * (w0 + w1) * dt + np.cross(w0, w1) * dt * dt / 12.0
    steps = rot.from_rotvec(dtheta)
    q = q_true[0].copy()
    for k in range(steps.shape[0]):
        q = rot.mul(q, steps[k])
    err_deg = np.rad2deg(rot.angle_between(rot.normalize(q), q_true[-1]))
    assert np.abs(rec.gyr).max() > 3.0  # a motion that turns fast enough to matter (rad/s)
    assert err_deg.max() < 0.1  # done-when of issue 2 (measured ~3e-4°)


def test_constant_spin_gives_constant_gyro_and_centripetal_acceleration():
    rate = 1.5  # rad/s about vertical
    rec = _ideal(spinning_pelvis(rate), 3.0, 200.0)
    s = rec.sensors.index("pelvis")
    w_world = rot.rotate(rec.q_world_from_sensor[:, s], rec.gyr[:, s])
    assert np.abs(w_world - [0, 0, rate]).max() < 1e-9
    # The pelvis sensor sits 0.10 m behind the rotation axis: horizontal specific force ω² r towards it.
    f_world = rot.rotate(rec.q_world_from_sensor[:, s], rec.acc[:, s])
    r = abs(site_by_name("pelvis").surface_m[2])
    assert np.abs(np.linalg.norm(f_world[:, :2], axis=-1) - rate**2 * r).max() < 1e-8
    assert np.abs(f_world[:, 2] - G).max() < 1e-9


def test_swinging_forearm_matches_the_analytic_pendulum():
    amp, f = 0.8, 1.0
    rec = _ideal(swinging_forearm(amp, f), 3.0, 500.0)
    s = rec.sensors.index("left_wrist")
    t = np.arange(rec.n_samples) / 500.0
    wt = 2 * np.pi * f
    theta_d = amp * wt * np.cos(wt * t)
    theta_dd = -amp * wt * wt * np.sin(wt * t)
    site = site_by_name("left_wrist")
    dx = site.fraction * rec.extras["truth_offsets"][JOINT_INDEX["left_wrist"], 0]
    # Elbow turns about the (vertical) segment y axis: gyro = θ̇ ŷ; specific force = (−θ̇² d, g, −θ̈ d).
    expected_w = np.stack([0 * t, theta_d, 0 * t], -1)
    expected_f = np.stack([-(theta_d**2) * dx, G + 0 * t, -theta_dd * dx], -1)
    # A cubic spline through 120 Hz keyframes of a 1 Hz sine errs by O(h³) in the rate and by
    # ~(ωh)²/12 ≈ 2.3e-4 (relative) in the second derivative.
    assert np.abs(rec.gyr[:, s] - expected_w).max() < 1e-4 * amp * wt
    assert np.abs(rec.acc[:, s] - expected_f).max() < 1e-3 * amp * wt * wt * dx


def test_accelerometer_is_second_derivative_of_position_minus_gravity():
    rec = _ideal(lively(), 4.0, 1000.0)
    p = rec.extras["truth_pos_world"]
    h = 1e-3
    a_fd = (p[2:] - 2 * p[1:-1] + p[:-2]) / h**2
    f_world = rot.rotate(rec.q_world_from_sensor, rec.acc)[1:-1] - [0, 0, G]
    assert np.abs(a_fd).max() > 5.0  # it does accelerate (m/s²)
    # Central differences err by h²/12·p'''' (~1e-3 m/s² here).
    assert np.abs(a_fd - f_world).max() < 0.01


def test_truth_at_motion_frames_equals_forward_kinematics():
    m = lively()
    rec = _ideal(m, 5.0, 60.0)  # output instants = the motion's frames
    q_j, p_j = motion_kinematics(m)
    q_s, p_s = sensor_poses(q_j, p_j, m.offsets)
    q_w = rec.extras["truth_q_world_from_smpl"]
    n = rec.n_samples
    assert rot.angle_between(rec.q_world_from_sensor, rot.mul(q_w, q_s[:n])).max() < 1e-8
    assert np.abs(rec.extras["truth_pos_world"] - rot.rotate(q_w, p_s[:n])).max() < 1e-9


def test_truth_joint_rotations_reproduce_sensor_orientations_between_frames():
    m = lively()
    rec = _ideal(m, 3.0, 333.0)  # instants between the motion's frames
    joints = rot.from_rotvec(rec.extras["truth_joint_rotvec"].astype(float))
    q_j, p_j = forward_kinematics(joints, m.offsets, rec.extras["truth_root_pos"])
    q_s, p_s = sensor_poses(q_j, p_j, m.offsets, DEFAULT_SITES)
    q_w = rec.extras["truth_q_world_from_smpl"]
    # float32 storage of the joints limits agreement to ~1e-6 rad per joint along a 7-joint chain.
    assert rot.angle_between(rec.q_world_from_sensor, rot.mul(q_w, q_s)).max() < 2e-5
    assert np.abs(rec.extras["truth_pos_world"] - rot.rotate(q_w, p_s)).max() < 2e-5


@pytest.mark.parametrize("rate_hz", [60.0, 100.0, 250.0, 1000.0])
def test_output_rate_is_independent_of_the_motion_rate(rate_hz):
    # Same trajectory sampled at any rate: at shared instants (every 0.5 s) the signals agree exactly.
    rec = _ideal(lively(seconds=3.0), 3.0, rate_hz)
    ref = _ideal(lively(seconds=3.0), 3.0, 1000.0)
    assert rec.n_samples == int(3.0 * rate_hz)
    assert np.all(np.diff(rec.t_ns) == pytest.approx(1e9 / rate_hz, abs=1))
    k = (np.arange(6) * 0.5 * rate_hz).astype(int)
    k_ref = (np.arange(6) * 500).astype(int)
    for name in ("acc", "gyr", "mag"):
        assert np.abs(getattr(rec, name)[k] - getattr(ref, name)[k_ref]).max() < 1e-9


def test_motion_frame_rate_changes_signals_only_by_interpolation_error():
    # The same analytic motion given at 60 Hz and at 120 Hz yields nearly the same 200 Hz signals.
    a = _ideal(lively(seconds=3.0, rate_hz=60.0), 3.0, 200.0)
    b = _ideal(lively(seconds=3.0, rate_hz=120.0), 3.0, 200.0)
    gyr_scale = np.abs(b.gyr).max()
    assert np.abs(a.gyr - b.gyr).max() < 0.01 * gyr_scale
    assert rot.angle_between(a.q_world_from_sensor, b.q_world_from_sensor).max() < np.deg2rad(0.1)
