"""Each weak-model step recovers known parameters from noiseless data (thesis eq. 3.5, 3.7, 3.9, 3.10)."""

from __future__ import annotations

import numpy as np
import pytest

from imocap.core import rotations as rot
from imocap.core.calibration import weak_acc, weak_mag
from imocap.core.calibration.board_motion import ProtocolConfig
from imocap.core.calibration.board_sim import truth_calibration
from imocap.core.calibration.gauge import acc_gauge_rotation, to_acc_gauge
from imocap.core.calibration.weak_ensemble import fit_weak_ensemble, rest_means

G = 9.81


def _gauged_truth(rec, s):
    return to_acc_gauge(truth_calibration(rec)[rec.sensors[s]])


def test_free_fall_gives_the_accelerometer_bias(clean_board):
    rec, seg = clean_board
    for f in seg.of_kind("fall"):
        b = weak_acc.free_fall_bias(rec.acc[f.use[0] : f.use[1]])
        np.testing.assert_allclose(b, rec.extras["truth_bias_acc"][0], atol=1e-12)


def test_norm_fit_with_the_bias_gives_the_gauged_accelerometer_S(clean_board):
    rec, seg = clean_board
    means = rest_means(rec.acc, seg.of_kind("rest"))
    for s in range(3):
        truth = _gauged_truth(rec, s).acc
        est = weak_acc.norm_fit_given_bias(means[:, s], truth.b, G)
        np.testing.assert_allclose(est.S, truth.S, atol=1e-9)


def _true_rotation(rec, s, a, b):
    """R_{s(b) ← s(a)} in the gauge frame, from the true orientations."""
    q = rec.q_world_from_sensor[:, s]
    Q = acc_gauge_rotation(rec.extras["truth_S_acc"][s])
    return Q @ rot.to_matrix(rot.mul(rot.conj(q[b]), q[a])) @ Q.T


def test_rotations_between_positions_give_accelerometer_S_and_b(clean_board):
    """(3.7) with exact rotations and the free-fall equations: all 12 parameters."""
    rec, seg = clean_board
    rests = seg.of_kind("rest")
    means = rest_means(rec.acc, rests)
    falls = np.array([rec.acc[f.use[0] : f.use[1]].mean(axis=0) for f in seg.of_kind("fall")])
    pairs = [(k, k + 1) for k in range(len(rests) - 1) if seg.neighbours(rests[k])[1].kind != "fall"]
    for s in range(3):
        R = np.array([_true_rotation(rec, s, rests[i].use[0], rests[j].use[0]) for i, j in pairs])
        i_from, i_to = [i for i, _ in pairs], [j for _, j in pairs]
        est = weak_acc.refine_between_positions(means[i_from, s], means[i_to, s], R, falls[:, s], means[:, s], G)
        truth = _gauged_truth(rec, s).acc
        np.testing.assert_allclose(est.S, truth.S, atol=1e-9)
        np.testing.assert_allclose(est.b, truth.b, atol=1e-9)


def test_rotations_in_motion_give_the_full_magnetometer_model(clean_board):
    """(3.10) against the rest before each transition, exact rotations, the field intensity given."""
    rec, seg = clean_board
    for s in range(1):
        y_ref, y, R = [], [], []
        for t in seg.of_kind("transition"):
            before, _ = seg.neighbours(t)
            ref = rec.mag[before.use[0] : before.use[1], s].mean(axis=0)
            for k in range(t.start, t.stop, 7):
                y_ref.append(ref)
                y.append(rec.mag[k, s])
                R.append(_true_rotation(rec, s, before.use[0], k))
        y_norm = rest_means(rec.mag, seg.of_kind("rest"))[:, s]
        est = weak_mag.fit_rotation_model(np.array(y_ref), np.array(y), np.array(R), rec.meta["earth_field_ut"], y_norm)
        truth = _gauged_truth(rec, s).mag
        np.testing.assert_allclose(est.S, truth.S, atol=1e-9)
        np.testing.assert_allclose(est.b, truth.b, atol=1e-7)


def test_hard_iron_is_the_middle_of_the_extremes():
    """(3.9) is exact for a diagonal S when the field visits ±every axis."""
    S, b = np.diag([1.1, 0.9, 1.05]), np.array([12.0, -3.0, 7.5])
    field = 48.6 * np.concatenate([np.eye(3), -np.eye(3), 0.3 * np.random.default_rng(0).normal(size=(50, 3))])
    np.testing.assert_allclose(weak_mag.hard_iron_minmax(field @ S.T + b, reject=0.0), b, atol=1e-12)


def test_the_weak_pipeline_recovers_every_triad_from_a_noiseless_protocol(clean_board):
    """Segmentation → five learners → mean, no shortcut: acc and gyro to 1e-6; the magnetometer's in-motion
    rotations are trapezoid-integrated (O(dt²)), so its S to 1e-5."""
    rec, seg = clean_board
    ens = fit_weak_ensemble(rec, seg, n_learners=2)
    est = ens.mean()
    for s, name in enumerate(rec.sensors):
        truth = _gauged_truth(rec, s)
        for t, tol_S, tol_b in (("acc", 1e-6, 1e-6), ("gyr", 1e-6, 1e-9), ("mag", 1e-5, 1e-3)):
            np.testing.assert_allclose(getattr(est[name], t).S, getattr(truth, t).S, atol=tol_S, err_msg=t)
            np.testing.assert_allclose(getattr(est[name], t).b, getattr(truth, t).b, atol=tol_b, err_msg=t)


def test_the_pipeline_with_datasheet_noise_beats_no_calibration(noisy_board):
    rec, seg = noisy_board
    est = fit_weak_ensemble(rec, seg, n_learners=2).mean()
    for s, name in enumerate(rec.sensors):
        truth = _gauged_truth(rec, s)
        for t, tol_S in (("acc", 2e-3), ("gyr", 2e-3), ("mag", 5e-3)):
            assert np.abs(getattr(est[name], t).S - getattr(truth, t).S).max() < tol_S, t


@pytest.mark.parametrize("step", ["turns", "fall", "positions"])
def test_a_missing_step_is_named(step):
    from imocap.core.calibration.board_sim import STEPS, simulate_board
    from imocap.core.calibration.protocol_check import ProtocolMissing

    rec = simulate_board(2, seed=3, steps=tuple(s for s in STEPS if s != step), config=ProtocolConfig.quick())
    with pytest.raises(ProtocolMissing, match={"turns": "#1", "fall": "#2", "positions": "#3"}[step]):
        fit_weak_ensemble(rec)
