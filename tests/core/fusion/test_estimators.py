"""The node-side and calibration estimators: quasi-static detection, gyro bias (eq. 4.5–4.7),
online accelerometer/magnetometer bias (eq. 4.18) and the magnetic reference gate."""

from __future__ import annotations

import numpy as np
import pytest
from fusion_signals import FIELD_ENU, synth, wobble

from imocap.core import rotations as rot
from imocap.core.fusion.gyro_bias import GyroBiasEstimator, interval_rate_update
from imocap.core.fusion.mag_reference import MagReference
from imocap.core.fusion.online_calibration import AccBiasEstimator, MagBiasEstimator
from imocap.core.fusion.params import Ekf2Params
from imocap.core.fusion.quasi_static import QuasiStaticDetector

P = Ekf2Params()
V0 = P.bias_sigma_init**2  # (rad/s)², the bias variance before anything is learnt


def test_quasi_static_needs_steadiness_for_qs_min_s_and_rejects_motion_and_slow_turns():
    rest = synth(seconds=2.0, rate=200.0)
    det = QuasiStaticDetector()
    states = [det.update(rest["gyr"][k], rest["acc"][k], np.zeros(3), 1 / 200, P, V0) for k in range(400)]
    first = int(np.argmax(states))
    # steady from the start once the low-passed deviations settle; quasi-static qs_min_s later
    assert 0.5 <= first / 200 <= 1.5
    assert all(states[first:])
    moving = synth(seconds=2.0, rate=200.0, rate_fn=wobble)
    det = QuasiStaticDetector()
    assert not any(det.update(moving["gyr"][k], moving["acc"][k], np.zeros(3), 1 / 200, P, V0) for k in range(400))
    # a slow steady turn (0.1 rad/s) has tiny deviations but is motion
    turn = synth(seconds=3.0, rate=200.0, rate_fn=lambda t: np.tile([0.0, 0.0, 0.1], (len(t), 1)))
    det = QuasiStaticDetector()
    assert not any(det.update(turn["gyr"][k], turn["acc"][k], np.zeros(3), 1 / 200, P, V0) for k in range(600))


def test_interval_ekf_measures_a_slow_true_turn_from_gravity_and_field():
    # eq. 4.6/4.7 over an interval: the directions at its start, turned by the corrected rate, match now
    true_rate = np.array([0.004, -0.003, 0.002])
    T = 20.0
    q_end = rot.from_rotvec(true_rate * T)
    g0, m0 = np.array([0.0, 0.0, 1.0]), FIELD_ENU / np.linalg.norm(FIELD_ENU)
    g1, m1 = rot.rotate(rot.conj(q_end), g0), rot.rotate(rot.conj(q_end), m0)
    prior = true_rate + np.array([0.01, 0.01, -0.01])  # the gyro says otherwise (bias error)
    post, cov = interval_rate_update(prior, np.eye(3) * 0.02**2, T, [(g0, g1, 1e-4), (m0, m1, 3e-4)], 0.0)
    assert np.allclose(post, true_rate, atol=2e-5)
    assert np.all(np.sqrt(np.diag(cov)) < 1e-4)


def test_gyro_bias_converges_at_rest_within_1e_4_rad_s():
    bias = np.array([0.008, -0.004, -0.004])  # BROAD's trial 24 bias (rad/s)
    d = synth(seconds=30.0, rate=200.0, gyr_bias=bias, seed=3)
    est = GyroBiasEstimator.create(P)
    det = QuasiStaticDetector()
    for k in range(len(d["gyr"])):
        qs = det.update(d["gyr"][k], d["acc"][k], est.b, 1 / 200, P, float(np.max(np.diag(est.P))))
        est.update(d["gyr"][k], d["acc"][k], d["mag"][k], qs, 9.81, 1 / 200, P)
    # Table 4.2 reports ±1e-4 rad/s; the axis about gravity is seen by the field only (horizontal
    # part 15.5 of 44 µT at 0.7 µT noise) and the quasi-static prior, so it is ~3× less precise
    assert np.max(np.abs(est.b[:2] - bias[:2])) < 1e-4
    assert abs(est.b[2] - bias[2]) < 3e-4


def test_gyro_bias_is_never_updated_during_motion():
    d = synth(seconds=5.0, rate=200.0, rate_fn=wobble, gyr_bias=0.01)
    est = GyroBiasEstimator.create(P)
    for k in range(len(d["gyr"])):
        est.update(d["gyr"][k], d["acc"][k], d["mag"][k], False, 9.81, 1 / 200, P)
    assert np.all(est.b == 0.0)


@pytest.mark.parametrize("guard", [0.5, 0.0])
def test_a_re_solve_just_before_motion_is_undone(guard):
    """Rest, then a gentle onset (rate ramping up over 1 s, as a walk starts): the detector notices the
    motion ~2·qs_tau late, after a re-solve has taken the onset's turn for bias. With the guard
    (default 0.5 s) that re-solve is undone; without it (0) the bias is off by ~1 mrad/s (a walk's
    gentler onset, bench/converge_probe.py: 24 mrad/s)."""
    p = P.replace(bias_end_guard_s=guard)
    # onset at 1.3 s: the interval (from ~1.0 s) is re-solved at 1.5 s while the turn has begun
    ramp = lambda t: np.clip(t - 1.3, 0.0, 1.0)[:, None] * np.array([0.0, 0.6, 0.4])  # noqa: E731
    d = synth(seconds=4.0, rate=200.0, rate_fn=ramp, noise=False)
    est = GyroBiasEstimator.create(P)
    det = QuasiStaticDetector()
    for k in range(len(d["gyr"])):
        qs = det.update(d["gyr"][k], d["acc"][k], est.b, 1 / 200, p, float(np.max(np.diag(est.P))))
        est.update(d["gyr"][k], d["acc"][k], d["mag"][k], qs, 9.81, 1 / 200, p)
    error = np.linalg.norm(est.b)  # the true bias is 0
    if guard > 0:
        assert error < 1e-5
    else:
        assert error > 5e-4  # the failure the guard exists for (measured 1.1e-3 rad/s)


def test_mag_bias_estimator_finds_a_hard_iron_offset_while_the_sensor_turns():
    offset = np.array([4.0, -12.0, 20.0])  # µT, a magnet fixed to the board
    d = synth(seconds=20.0, rate=200.0, rate_fn=wobble, seed=5)
    mag = d["mag"] + offset
    est = MagBiasEstimator.create(P)
    q = d["q"]
    for k in range(1, len(mag)):
        q_delta = rot.mul(rot.conj(q[k - 1]), q[k])
        est.update(mag[k], q_delta, 1 / 200, P)
    # the estimate itself is within 0.5 µT; the applied offset holds back a few % along the axes
    # it knows least (weight (I + (cov/σ_a²)²)⁻¹), so allow 1.5 µT (the field itself is 44 µT)
    assert np.linalg.norm(est.b_est - offset) < 0.5
    assert np.linalg.norm(est.b - offset) < 1.5
    assert est.engaged


def test_mag_bias_estimator_applies_nothing_in_a_clean_field():
    d = synth(seconds=20.0, rate=200.0, rate_fn=wobble, seed=6)
    est = MagBiasEstimator.create(P)
    for k in range(1, len(d["mag"])):
        est.update(d["mag"][k], rot.mul(rot.conj(d["q"][k - 1]), d["q"][k]), 1 / 200, P)
    assert np.all(est.b == 0.0) and not est.engaged


def test_acc_bias_estimator_reduces_the_norm_deviation_over_several_poses():
    bias = np.array([0.15, -0.1, 0.08])  # m/s²
    est = AccBiasEstimator.create(P.replace(acc_calib=True))
    p = P.replace(acc_calib=True, acc_bias_sigma=0.3)
    poses = [rot.from_rotvec(v) for v in ([0, 0, 0], [1.5, 0, 0], [-1.5, 0, 0], [0, 1.5, 0], [0, -1.5, 0], [3.1, 0, 0])]
    for _ in range(3):
        for q in poses:
            up = rot.rotate(rot.conj(q), [0.0, 0.0, 1.0])
            for _ in range(4):  # 2 s of quasi-static time per pose, one step per 0.5 s
                est.update(9.81 * up + bias, up, 1e-6, True, 9.81, 0.5, p)
    before = max(abs(np.linalg.norm(9.81 * rot.rotate(rot.conj(q), [0, 0, 1.0]) + bias) - 9.81) for q in poses)
    after = max(abs(np.linalg.norm(9.81 * rot.rotate(rot.conj(q), [0, 0, 1.0]) + bias - est.b) - 9.81) for q in poses)
    assert after < 0.2 * before
    assert np.linalg.norm(est.b - bias) < 0.03


def _feed_reference(ref: MagReference, fields: np.ndarray, p: Ekf2Params, omega: float = 0.0):
    up = np.array([0.0, 0.0, 1.0])
    return [ref.observe(m, up, up, rot.identity(), omega, 0.01, p) for m in fields]


def test_reference_gate_rejects_a_norm_change_and_accepts_the_field_again_when_it_returns():
    p = P
    clean = np.tile(FIELD_ENU, (200, 1))
    ref = MagReference()
    obs = _feed_reference(ref, clean, p)
    assert ref.ready and ref.n_ref == pytest.approx(np.linalg.norm(FIELD_ENU))
    assert all(o.use for o in obs)
    magnet = np.tile(FIELD_ENU * 1.3, (100, 1))  # norm +30 %
    obs = _feed_reference(ref, magnet, p)
    assert not obs[-1].use and obs[-1].disturbed
    obs = _feed_reference(ref, clean, p)
    assert obs[-1].use and not obs[-1].disturbed


def test_reference_accepts_a_stable_new_field_only_after_max_reject_time():
    p = P.replace(mag_max_reject_s=3.0, mag_new_field_s=1.0)
    ref = MagReference()
    _feed_reference(ref, np.tile(FIELD_ENU, (300, 1)), p)  # ready after 1 s, then confirmed (2 s accepted)
    other_room = FIELD_ENU * np.array([1.0, 1.3, 1.2])  # stable, different norm and dip
    obs = _feed_reference(ref, np.tile(other_room, (500, 1)), p)
    resets = [k for k, o in enumerate(obs) if o.ref_reset]
    assert len(resets) == 1 and resets[0] * 0.01 == pytest.approx(3.0, abs=0.05)
    assert obs[-1].use


def test_a_reference_taken_in_motion_is_reseated_on_the_stable_field_before_it_is_confirmed():
    """Averaged while the sensor moves, the accelerometer's up is off and so is the reference dip; the
    gate then rejects the true field for good. Never confirmed, it is re-seated after mag_reseat_s,
    keeping ψ_ref (no heading reset) — bench/converge_probe.py measures the effect on whole filters."""
    p = P
    up = np.array([0.0, 0.0, 1.0])
    moving_up = rot.rotate(rot.from_rotvec([np.radians(12.0), 0.0, 0.0]), up)  # 12° off: body acceleration
    ref = MagReference()
    for _ in range(100):  # the first mag_init_s = 1 s, dip against the wrong up
        ref.observe(FIELD_ENU, moving_up, up, rot.identity(), 0.0, 0.01, p)
    true_dip = np.arcsin(np.dot(up, FIELD_ENU / np.linalg.norm(FIELD_ENU)))
    assert ref.ready and abs(ref.dip_ref - true_dip) > p.mag_dip_gate
    obs = _feed_reference(ref, np.tile(FIELD_ENU, (400, 1)), p)
    first_use = next(k for k, o in enumerate(obs) if o.use)
    assert first_use * 0.01 == pytest.approx(p.mag_reseat_s, abs=0.05)
    assert all(o.use for o in obs[first_use:]) and not any(o.ref_reset for o in obs)
    assert ref.dip_ref == pytest.approx(true_dip, abs=1e-3) and ref.psi_ref == 0.0


def test_a_reference_is_not_reseated_while_the_filter_is_converging():
    p = P
    up = np.array([0.0, 0.0, 1.0])
    moving_up = rot.rotate(rot.from_rotvec([np.radians(12.0), 0.0, 0.0]), up)
    ref = MagReference()
    for _ in range(100):
        ref.observe(FIELD_ENU, moving_up, up, rot.identity(), 0.0, 0.01, p)
    obs = [ref.observe(FIELD_ENU, up, up, rot.identity(), 0.0, 0.01, p, converged=False) for _ in range(400)]
    assert not any(o.use for o in obs)


def test_field_accepted_while_converging_does_not_confirm_the_reference():
    """A wrong up (unconverged tilt) can make the field agree with a wrong reference dip; that
    agreement confirms nothing, so once converged the reference is still re-seated on the true field."""
    p = P
    up = np.array([0.0, 0.0, 1.0])
    moving_up = rot.rotate(rot.from_rotvec([np.radians(12.0), 0.0, 0.0]), up)
    ref = MagReference()
    for _ in range(100):  # the first mag_init_s = 1 s, dip against the wrong up
        ref.observe(FIELD_ENU, moving_up, up, rot.identity(), 0.0, 0.01, p)
    agree = [ref.observe(FIELD_ENU, moving_up, moving_up, rot.identity(), 0.0, 0.01, p, False) for _ in range(300)]
    assert all(o.use for o in agree) and ref.confirm_time == 0.0  # 3 s accepted, but while converging
    obs = _feed_reference(ref, np.tile(FIELD_ENU, (400, 1)), p)  # converged: the true up
    first_use = next(k for k, o in enumerate(obs) if o.use)
    assert first_use * 0.01 == pytest.approx(p.mag_reseat_s, abs=0.05)
    true_dip = np.arcsin(np.dot(up, FIELD_ENU / np.linalg.norm(FIELD_ENU)))
    assert ref.dip_ref == pytest.approx(true_dip, abs=1e-3)


def test_a_restarted_field_smoothing_sees_no_residual_in_a_turning_but_consistent_field():
    """Eq. 4.19 carries the smoothed fields by each step's rotation; after a restart they start one step
    back, so a turning sensor in a clean field shows no residual (a window's turn is several degrees)."""
    p = P
    step = rot.from_rotvec([0.0, 0.0, np.radians(5.0)])  # the sensor turns 5° per step
    q = rot.identity()
    ref = MagReference()
    up = np.array([0.0, 0.0, 1.0])
    for k in range(40):
        q = rot.mul(q, step)
        if k == 20:
            ref.restart_smoothing()
        ref.observe(rot.rotate(rot.conj(q), FIELD_ENU), up, up, step, 0.0, 0.02, p)
        if k >= 20:
            assert ref.last_residual < 1e-9, (k, ref.last_residual)


@pytest.mark.parametrize("lag_samples", [0, 3])
def test_magnetometer_lag_is_estimated_from_field_changes_against_the_gyro(lag_samples):
    from imocap.core.fusion.mag_latency import MagLatency

    rate = 200.0
    d = synth(seconds=40.0, rate=rate, rate_fn=lambda t: 2.0 * wobble(3.0 * t), seed=7)  # fast turns
    mag = np.roll(d["mag"], lag_samples, axis=0)  # the field lags by lag_samples / rate
    est = MagLatency.create(P)
    q = d["q"]
    for k in range(1, len(mag)):
        lag = est.update(mag[k], d["gyr"][k], rot.mul(rot.conj(q[k - 1]), q[k]), 1 / rate, P)
    assert lag == pytest.approx(lag_samples / rate, abs=0.003)  # s
