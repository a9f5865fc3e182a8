"""The two-tier calibration model (thesis §3.7): its pieces on exact cases, and the method on a small board."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from imocap.core.calibration.board_motion import ProtocolConfig  # noqa: E402
from imocap.core.calibration.board_sim import simulate_board  # noqa: E402
from imocap.core.calibration.labels import segment_labels  # noqa: E402
from imocap.core.calibration.methods import MethodOptions, calibrate_weak  # noqa: E402
from imocap.core.calibration.report import report_numbers  # noqa: E402
from imocap.core.calibration.result import result_to_json  # noqa: E402
from imocap.core.calibration.segmentation import segment  # noqa: E402
from imocap.train.calibration import constraints  # noqa: E402
from imocap.train.calibration.fine_tune import FineTuneParams, fine_tune  # noqa: E402
from imocap.train.calibration.mc_dropout import predictive_moments  # noqa: E402
from imocap.train.calibration.method import calibrate_two_tier, full_scales, sigma_arrays, turn_targets  # noqa: E402
from imocap.train.calibration.problem import TriadProblem, span_weights  # noqa: E402
from imocap.train.calibration.two_tier_net import TwoTierNet  # noqa: E402


def test_mc_variance_is_mean_of_variances_plus_variance_of_means():
    means = np.array([[1.0, 0.0, 0.0], [3.0, 0.0, 0.0]])  # two passes
    variances = np.array([0.5, 1.5])  # different aleatoric variance per pass
    mean, epi, ale = predictive_moments(means, variances)
    assert mean[0] == 2.0
    assert epi[0] == 1.0  # ((1-2)^2 + (3-2)^2) / 2
    assert ale == 1.0  # (0.5 + 1.5) / 2, not either pass's alone (eq. 3.13 without the pass index)


def test_span_weights_integrate_a_line_exactly():
    x = 0.3 * np.arange(20) + 1.0  # linear in the sample index
    first, w = span_weights(2.25, 13.6)
    exact = (0.15 * 13.6**2 + 13.6) - (0.15 * 2.25**2 + 2.25)
    assert np.isclose(w @ x[first : first + len(w)], exact, rtol=1e-12)


def test_full_turn_residual_vanishes_at_the_true_rate():
    rate = torch.full((1, 2, 50, 3), 0.0)
    rate[..., 2] = 2.0 * math.pi / 1.0  # 2π over 100 samples of 0.01 s
    weights = torch.full((2, 50), 0.01)
    var = torch.full((1, 2, 50), 1e-4)
    nll = constraints.full_turn(rate, var, weights, 2.0 * math.pi)
    assert np.isclose(float(nll), math.log(100 * 1e-8), rtol=1e-5)  # only the log-variance term is left
    assert float(constraints.full_turn(rate * 1.01, var, weights, 2.0 * math.pi)) > float(nll) + 1.0


def _weak_net(rng):
    S_inv = np.eye(3) + 0.02 * rng.standard_normal((2, 5, 3, 3))
    b = 0.1 * rng.standard_normal((2, 5, 3))
    net = TwoTierNet(2, 5, 16, 0.2, correction_scale=0.1)
    net.init_from_weak(S_inv, b, 10.0, -3.0, torch.Generator().manual_seed(0))
    return net, S_inv, b


def test_ours_i_starts_as_the_weak_ensemble():
    rng = np.random.default_rng(0)
    net, S_inv, b = _weak_net(rng)
    y = rng.uniform(-5, 5, (2, 4, 30, 3))
    with torch.no_grad():
        mu_n, log_var = net(torch.as_tensor(y / 10.0, dtype=torch.float32), net.draw_masks(4, None, train=False))
    expected = np.einsum("nkij,nbtkj->nbti", S_inv, y[:, :, :, None] - b[:, None, None]) / 5
    assert np.allclose(mu_n.numpy() * 10.0, expected, atol=1e-5)
    assert np.allclose(log_var.numpy(), -3.0, atol=0.5)  # the bias, plus a small random head


def test_keep_rotation_removes_a_rotation_and_keeps_a_stretch():
    rng = np.random.default_rng(1)
    net, _, _ = _weak_net(rng)
    net.keep_rotation()  # stores the initial rotations
    W0 = net.W_in.detach().clone().reshape(2, 5, 3, 3)
    skew = torch.tensor([[0.0, -1e-3, 0.0], [1e-3, 0.0, 0.0], [0.0, 0.0, 0.0]])
    stretch = torch.diag(torch.tensor([1e-3, 0.0, -1e-3]))
    with torch.no_grad():
        Q0 = net._Q0
        net.W_in.copy_((Q0 @ (Q0.transpose(-1, -2) @ W0 + skew + stretch)).reshape_as(net.W_in))
    net.keep_rotation()
    D = Q0.transpose(-1, -2) @ (net.W_in.detach().reshape(2, 5, 3, 3) - W0)
    assert torch.allclose(D, stretch.expand_as(D), atol=5e-6)  # float32 rounding


@pytest.fixture(scope="module")
def small_board():
    rec = simulate_board(3, seed=5, config=ProtocolConfig.quick())
    seg = segment(rec.acc, rec.gyr, rec.mag, rec.rate_hz)
    options = MethodOptions(seed=0)
    return rec, seg, options, calibrate_weak(rec, seg, options)


def _gyro_problem(rec, seg, weak_options):
    labels = segment_labels(seg, rec.n_samples)
    S_inv, b = weak_options.ensemble.inverse_arrays("gyr")
    fs = full_scales(rec.meta)[1]["gyr"]
    gyr = rec.gyr.transpose(1, 0, 2)
    return TriadProblem("gyr", gyr, fs, 1 / rec.rate_hz, labels, S_inv, b, 1.0, turn_targets(seg))


def test_fine_tuning_is_deterministic_with_a_seed(small_board):
    rec, seg, options, _ = small_board
    prob = _gyro_problem(rec, seg, options)
    params = FineTuneParams(max_steps=4, val_every=2, batch=8)
    first, again = fine_tune(prob, params), fine_tune(prob, params)
    other = fine_tune(prob, FineTuneParams(max_steps=4, val_every=2, batch=8, seed=1))
    assert all(torch.equal(a, b) for a, b in zip(first.net.parameters(), again.net.parameters(), strict=True))
    assert not all(torch.equal(a, b) for a, b in zip(first.net.parameters(), other.net.parameters(), strict=True))


def _run(small_board, init: str):
    rec, seg, options, weak = small_board
    result = calibrate_two_tier(rec, seg, options, FineTuneParams(max_steps=4, val_every=2, init=init, batch=8))
    assert set(result.sensors) == set(rec.sensors)
    for t in ("acc", "gyr", "mag"):
        s_static, s_dynamic = sigma_arrays(result, t)
        assert np.all(s_static > 0) and np.all(s_dynamic > 0)
    return result, weak


def test_ours_i_writes_a_full_calibration_near_the_weak_one(small_board):
    result, weak = _run(small_board, "weak")
    rec, seg = small_board[:2]
    json.dumps(result_to_json(result))  # the file and the report are plain JSON (an ndarray broke the report once)
    json.dumps(report_numbers(result, rec, seg))
    for name in result.sensors:  # four gentle steps stay at the weak ensemble's calibration
        for t in ("acc", "gyr", "mag"):
            assert np.allclose(getattr(result.sensors[name], t).S, getattr(weak.sensors[name], t).S, atol=2e-3)


@pytest.mark.slow
def test_model_ii_starts_far_from_the_weak_calibration(small_board):
    result, weak = _run(small_board, "random")
    name = next(iter(result.sensors))
    assert not np.allclose(result.sensors[name].gyr.S, weak.sensors[name].gyr.S, atol=2e-2)
