"""MC-dropout combination: the law of total variance on cases with known answers."""

from __future__ import annotations

import numpy as np

from imocap.core.pose.uncertainty import SIGMA_FLAG_RAD, combine, joint_bits, mc_dropout, uncertain_joints


def test_two_passes_give_the_mixture_variance():
    # passes μ = ±0.1 with σ_a = 0.2 and 0.4: mean 0, var(μ) = 0.01, mean σ_a² = (0.04 + 0.16)/2 = 0.1
    mu = np.array([[0.1], [-0.1]])
    logsig = np.log(np.array([[0.2], [0.4]]))
    e = combine(mu, logsig)
    assert np.allclose(e.mu, 0.0)
    assert np.allclose(e.sigma_epistemic, 0.1)
    assert np.allclose(e.sigma_aleatoric, np.sqrt(0.1))
    assert np.allclose(e.sigma_total**2, 0.1 + 0.01)  # σ² = mean σ_a² + var μ, not eq. 7.8's σ_e + Σσ_a²


def test_total_variance_equals_the_variance_of_samples_from_the_mixture():
    rng = np.random.default_rng(1)
    M = 8
    mu = rng.normal(0.0, 0.3, (M, 3))
    sig = rng.uniform(0.05, 0.5, (M, 3))
    e = combine(mu, np.log(sig))
    comp = rng.integers(0, M, (400_000, 3))
    draws = mu[comp, np.arange(3)] + sig[comp, np.arange(3)] * rng.standard_normal((400_000, 3))
    # 400k draws: the standard error of a std estimate is about σ/sqrt(2N) ≈ 0.1 %; 1 % tolerance
    assert np.allclose(draws.std(axis=0), e.sigma_total, rtol=0.01)


def test_one_pass_has_no_epistemic_part():
    e = combine(np.full((1, 45), 0.3), np.full((1, 45), np.log(0.05)))
    assert np.all(e.sigma_epistemic == 0.0)
    assert np.allclose(e.sigma_aleatoric, 0.05)


def test_mc_dropout_makes_one_call_of_windows_times_samples_rows():
    calls = []

    def run(x, stochastic):
        calls.append((x.shape, stochastic))
        B, T, _ = x.shape
        mu = np.zeros((B, T, 45), np.float32) + x[..., :1]
        mu[1::2] += 0.5  # odd rows differ: a spread of 0.25 (std of {0, 0.5})
        return mu, np.full((B, T, 45), np.log(0.1), np.float32)

    x = np.stack([np.full((7, 30), 1.0), np.full((7, 30), 2.0), np.full((7, 30), 3.0)]).astype(np.float32)
    e = mc_dropout(run, x, samples=4)
    assert calls == [((12, 7, 30), True)]
    assert e.mu.shape == (3, 7, 45)
    assert np.allclose(e.mu[:, 0, 0], [1.25, 2.25, 3.25])  # each window's own 4 rows
    assert np.allclose(e.sigma_epistemic, 0.25)
    assert np.allclose(e.sigma_aleatoric, 0.1, rtol=1e-6)
    calls.clear()
    e1 = mc_dropout(run, x, samples=1)
    assert calls == [((3, 7, 30), False)] and np.all(e1.sigma_epistemic == 0)


def test_joints_above_the_threshold_are_flagged_by_bit():
    s = np.full((2, 24, 3), 0.01)
    s[0, 18, 1] = SIGMA_FLAG_RAD + 0.01  # left elbow
    s[1, 0, 0] = s[1, 23, 2] = 1.0
    m = uncertain_joints(s)
    assert m[0].tolist() == [j == 18 for j in range(24)]
    assert joint_bits(m).tolist() == [1 << 18, 1 | (1 << 23)]


def test_keep_combines_only_the_chosen_window_positions():
    rng = np.random.default_rng(4)
    x = rng.normal(size=(2, 9, 30)).astype(np.float32)

    def run(xx, stochastic):
        B, T, _ = xx.shape
        mu = np.cumsum(xx[..., :1], axis=1) + np.arange(B)[:, None, None] * 0.1 + np.zeros((B, T, 45))
        return mu, np.zeros((B, T, 45)) + np.arange(T)[None, :, None] * 0.01

    full = mc_dropout(run, x, 3)
    part = mc_dropout(run, x, 3, keep=slice(4, 7))
    for f in ("mu", "sigma_aleatoric", "sigma_epistemic"):
        assert np.allclose(getattr(part, f), getattr(full, f)[:, 4:7])
