"""Unit tests of each EKF#2 step: the equations of thesis ch. 4 as implemented in the small modules."""

from __future__ import annotations

import numpy as np
import pytest

from imocap.core import rotations as rot
from imocap.core.fusion.acc_update import (
    AccPrefilter,
    acc_update,
    predicted_gravity,
    tilt_residual,
    tilt_residual_linear,
)
from imocap.core.fusion.adaptive_covariance import acc_density, acc_density_converging, mag_density
from imocap.core.fusion.information_fusion import fuse, fuse_thesis
from imocap.core.fusion.mag_update import field_update_3d, heading_residual, heading_update, predict_field
from imocap.core.fusion.params import Ekf2Params
from imocap.core.fusion.process_noise import predict_covariance, process_variance

P = Ekf2Params()
FIELD = np.array([0.0, 15.5, -41.0]) / np.linalg.norm([0.0, 15.5, -41.0])


def _est_with_error(q_true: np.ndarray, dtheta: np.ndarray) -> np.ndarray:
    """An estimate whose world-frame correction to the truth is dtheta: q_true = exp(dtheta) ⊗ q_est."""
    return rot.mul(rot.from_rotvec(-np.asarray(dtheta)), q_true)


def test_process_noise_grows_linearly_with_rate_beyond_threshold():
    # eq. 4.10: Q = dt (variance + scale · max(|ω| − threshold, 0))
    dt = 0.01
    assert process_variance(0.05, dt, P) == pytest.approx(dt * P.q_variance)
    assert process_variance(2.1, dt, P) == pytest.approx(dt * (P.q_variance + P.q_scale * 2.0))
    Pm = predict_covariance(np.eye(3) * 1e-4, process_variance(2.1, dt, P))
    assert np.allclose(Pm, np.eye(3) * (1e-4 + dt * (P.q_variance + P.q_scale * 2.0)))


def test_adaptive_covariances_stay_at_floor_below_threshold_and_grow_linearly_beyond():
    # eq. 4.12: norm deviation; 4.13: innovation (threshold widened by 3 predicted σ)
    assert acc_density_converging(9.81 + 0.3, 9.81, P) == pytest.approx(P.acc_variance)
    assert acc_density_converging(9.81 + 1.5, 9.81, P) == pytest.approx(P.acc_variance + P.acc_norm_scale * 1.0)
    assert acc_density(0.1, 0.0, P) == pytest.approx(P.acc_variance)
    assert acc_density(P.acc_threshold + 0.5, 0.0, P) == pytest.approx(P.acc_variance + P.acc_scale * 0.5)
    # a larger predicted tilt σ widens the threshold (no lock-out after a long disturbance)
    assert acc_density(P.acc_threshold + 0.05, 0.02, P) == pytest.approx(P.acc_variance)
    # eq. 4.20 below μ uses the 4.19 residual, eq. 4.21 above μ the inclination change
    slow = mag_density(0.5, P.mag_innov_threshold + 0.1, 0.0, P)
    fast = mag_density(P.mag_mu + 0.5, P.mag_innov_threshold + 0.1, 0.0, P)
    assert slow == pytest.approx(P.mag_variance + P.mag_innov_scale * 0.1)
    assert fast == pytest.approx(P.mag_variance)


def test_tilt_residual_recovers_a_large_tilt_error_exactly():
    q_true = rot.from_rotvec([0.3, -0.2, 1.0])
    err = np.array([0.6, -0.4, 0.0])  # 41° tilt error, no heading error
    q_est = _est_with_error(q_true, err)
    up_in_sensor = predicted_gravity(q_true)
    z, angle = tilt_residual(q_est, up_in_sensor)
    # the exact rotation vector (not the small-angle difference) of the tilt error
    assert np.allclose(z, err[:2], atol=1e-9)
    assert angle == pytest.approx(np.linalg.norm(err), abs=1e-9)


def test_linear_tilt_residual_is_the_small_tilt_error_plus_lateral_acceleration_over_g():
    q_true = rot.from_rotvec([0.1, 0.4, -2.0])
    err = np.array([0.01, -0.02, 0.0])
    q_est = _est_with_error(q_true, err)
    g = 9.81
    body = np.array([0.5, 0.0, 0.0])  # 0.5 m/s² eastward in the world
    f = rot.rotate(rot.conj(q_true), np.array([0.0, 0.0, g]) + body)
    z, e = tilt_residual_linear(q_est, f, g)
    # z ≈ (δθx, δθy) + (a_y, −a_x)/g; exact to second order in the error
    assert np.allclose(z, err[:2] + np.array([0.0, -0.5 / g]), atol=2e-3)
    assert e == pytest.approx(np.linalg.norm(z))


def test_prefilter_keeps_gravity_while_turning_and_averages_out_oscillating_acceleration():
    rate, seconds = 200.0, 6.0
    dt = 1.0 / rate
    omega = np.array([0.0, 0.0, 2.0])  # turning about the vertical at 2 rad/s with the sensor tilted
    q = rot.from_rotvec([0.5, 0.0, 0.0])
    pf = AccPrefilter()
    q_delta = rot.from_rotvec(omega * dt)
    for k in range(int(seconds * rate)):
        q = rot.mul(q, q_delta)
        shake = np.array([3.0 * np.sin(2 * np.pi * 2.0 * k * dt), 0.0, 0.0])  # ±3 m/s², 2 Hz, world x
        f = rot.rotate(rot.conj(q), np.array([0.0, 0.0, 9.81]) + shake)
        lp = pf.update(f, q_delta, 0.0, dt, 1.0)
    up = rot.rotate(q, lp / np.linalg.norm(lp))
    # the instantaneous reading is up to 17° off vertical; the carried average stays within 2°
    assert np.degrees(np.arccos(np.clip(up[2], -1, 1))) < 2.0


def test_acc_update_corrects_tilt_and_leaves_heading_variance():
    P0 = np.eye(3) * 1e-2
    dth, Pa = acc_update(P0, np.array([0.05, -0.02]), 1e-2)
    # equal prior and measurement variance: half of the residual is taken, variance halves
    assert np.allclose(dth, [0.025, -0.01, 0.0])
    assert np.allclose(np.diag(Pa), [5e-3, 5e-3, 1e-2])


def test_heading_residual_and_jacobian_match_finite_differences():
    q_true = rot.from_rotvec([0.2, -0.1, 2.5])
    m_sensor = rot.rotate(rot.conj(q_true), FIELD)
    z0, H, h2 = heading_residual(q_true, m_sensor, 0.0)
    assert z0 == pytest.approx(0.0, abs=1e-12)
    assert h2 == pytest.approx(FIELD[1] ** 2, rel=1e-9)
    for axis in range(3):
        d = np.zeros(3)
        d[axis] = 1e-6
        z, _, _ = heading_residual(_est_with_error(q_true, d), m_sensor, 0.0)
        assert z / 1e-6 == pytest.approx(H[axis], abs=1e-4)
    # a pure heading error of 10° is measured as 10° (exact, not linearised)
    z, _, _ = heading_residual(_est_with_error(q_true, [0, 0, np.radians(10)]), m_sensor, 0.0)
    assert z == pytest.approx(np.radians(10), abs=1e-12)
    # with a reference heading ψ_ref the residual is measured from it
    z, _, _ = heading_residual(q_true, m_sensor, 0.1)
    assert z == pytest.approx(-0.1, abs=1e-12)


def test_heading_update_moves_heading_by_the_kalman_fraction():
    P0 = np.diag([1e-4, 1e-4, 4e-3])
    dth, Pm = heading_update(P0, 0.1, np.array([0.0, 0.0, 1.0]), 4e-3)
    assert np.allclose(dth, [0.0, 0.0, 0.05])
    assert Pm[2, 2] == pytest.approx(2e-3)


def test_field_prediction_carries_a_world_fixed_vector_into_the_turned_sensor_frame():
    # eq. 4.19: after the sensor turns by q_Δ the same world vector reads q_Δ* ⊗ m ⊗ q_Δ
    q_prev = rot.from_rotvec([0.3, 0.2, -0.5])
    q_delta = rot.from_rotvec([0.05, -0.02, 0.1])
    m_prev = rot.rotate(rot.conj(q_prev), FIELD)
    m_now = rot.rotate(rot.conj(rot.mul(q_prev, q_delta)), FIELD)
    assert np.allclose(predict_field(m_prev, q_delta), m_now, atol=1e-12)


def test_corrected_information_fusion_equals_the_joint_update_and_thesis_form_is_overconfident():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(3, 3))
    P0 = A @ A.T * 1e-3 + np.eye(3) * 1e-4
    z_a, r_a = np.array([0.02, -0.01]), 2e-4
    H_m, z_m, r_m = np.array([0.3, -0.5, 1.0]), 0.04, 3e-4
    dth_a, P_a = acc_update(P0, z_a, r_a)
    dth_m, P_m = heading_update(P0, z_m, H_m, r_m)
    dth, Pf = fuse(P0, dth_a, P_a, dth_m, P_m)
    # joint Kalman update with both measurements
    H = np.vstack([np.eye(3)[:2], H_m])
    R = np.diag([r_a, r_a, r_m])
    K = P0 @ H.T @ np.linalg.inv(H @ P0 @ H.T + R)
    assert np.allclose(dth, K @ np.r_[z_a, z_m], atol=1e-12)
    assert np.allclose(Pf, (np.eye(3) - K @ H) @ P0, atol=1e-12)
    _, P_thesis = fuse_thesis(dth_a, P_a, dth_m, P_m)
    # the literal eq. 4.22 counts the prior twice: its variance is smaller than the true posterior
    assert np.trace(P_thesis) < np.trace(Pf)


def test_ekf1_field_update_corrects_a_heading_error_in_3d():
    q_true = rot.from_rotvec([0.0, 0.0, 0.7])
    q_est = _est_with_error(q_true, [0.0, 0.0, 0.02])
    m = rot.rotate(rot.conj(q_true), FIELD)
    # tilt known (the accelerometer pins it): the heading error is fully observable from the field
    dth, _ = field_update_3d(np.diag([1e-8, 1e-8, 1.0]), q_est, m, FIELD, 1e-9)
    assert dth[2] == pytest.approx(0.02, abs=1e-3)
