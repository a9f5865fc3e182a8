"""Sensor error models: truth recovered from the recording, statistics of the random processes, seeds."""

import numpy as np
import pytest
from scipy.integrate import quad
from sim_motions import lively, static_pose

from imocap.core.calibration.triad import TriadCalibration
from imocap.core.sim import ErrorConfig, synthesize_recording
from imocap.core.sim import errors as err
from imocap.core.sim.parts import get_part

TRIADS = ("acc", "gyr", "mag")


@pytest.fixture(scope="module")
def pair():
    """The same motion and seed, ideal and with every error except white noise and quantisation."""
    m = lively(seconds=6.0)
    ideal = synthesize_recording(m, 6.0, 200.0, seed=7, errors=False, ideal_signals=True)
    cfg = ErrorConfig().but(white_noise=False, quantisation=False)
    noisy = synthesize_recording(m, 6.0, 200.0, seed=7, errors=cfg)
    return ideal, noisy


def test_recording_is_S_times_truth_plus_bias(pair):
    ideal, rec = pair
    for triad in TRIADS:
        x, y = getattr(ideal, triad), getattr(rec, triad)
        S, b = rec.extras[f"truth_S_{triad}"], rec.extras[f"truth_bias_{triad}"]
        model = np.einsum("sij,tsj->tsi", S, x) + b
        ok = ~np.isnan(y)
        assert np.abs(y[ok] - model[ok]).max() < 1e-9  # eq. 3.1–3.3 with the recorded truth, exactly


def test_S_and_b_are_recovered_by_least_squares_from_the_recording(pair):
    # What a calibration would do: fit y = S x + b on the (noisy, quantised) recording; truth must match.
    m = lively(seconds=6.0)
    ideal, _ = pair
    rec = synthesize_recording(m, 6.0, 200.0, seed=7, errors=ErrorConfig().but(bias_drift=False, temperature=False))
    for triad, tol_S in (("acc", 2e-3), ("gyr", 2e-3)):
        x, y = getattr(ideal, triad), getattr(rec, triad)
        for s in range(len(rec.sensors)):
            A = np.c_[x[:, s], np.ones(len(x))]
            coef, *_ = np.linalg.lstsq(A, y[:, s], rcond=None)
            S_hat, b_hat = coef[:3].T, coef[3]
            S_true = rec.extras[f"truth_S_{triad}"][s]
            b_true = rec.extras[f"truth_bias_{triad}"][0, s]  # constant without drift and temperature
            assert np.abs(S_hat - S_true).max() < tol_S
            assert np.abs(b_hat - b_true).max() < 3 * get_part("icm20602").triad(triad).noise_sigma(200.0)


def test_truth_calibration_in_meta_undoes_the_errors(pair):
    ideal, rec = pair
    for s, name in enumerate(rec.sensors):
        cal = TriadCalibration.from_json(rec.meta["truth_calibration"]["sensors"][name]["gyr"])
        assert np.allclose(cal.S, rec.extras["truth_S_gyr"][s])
        assert np.allclose(cal.b, rec.extras["truth_bias_gyr"][:, s].mean(0))
        # Calibrating with the mean bias leaves only the bias variation over the recording.
        resid = cal.apply(rec.gyr[:, s]) - ideal.gyr[:, s]
        drift = rec.extras["truth_bias_gyr"][:, s] - cal.b
        assert np.abs(resid - np.linalg.solve(cal.S, drift.T).T).max() < 1e-9


def test_tolerances_are_drawn_within_the_datasheet_limits():
    spec = get_part("icm20602").gyr
    t = err.draw_triad_truth(spec, 3000, seed=1, triad="gyr", cfg=ErrorConfig())
    assert np.abs(t.scale).max() <= spec.scale_tol
    assert t.scale.std() == pytest.approx(spec.scale_tol / 3, rel=0.05)  # ±tol read as 3σ
    assert np.abs(t.b0).max() <= spec.bias_tol
    off = t.S - np.eye(3) * np.diagonal(t.S, axis1=1, axis2=2)[:, None, :]
    assert np.abs(off).max() < spec.cross_axis_tol * 1.05  # misalignment + non-orthogonality ≤ cross-axis


def test_magnetometer_carries_soft_and_hard_iron_of_the_node():
    spec = get_part("icm20602").mag
    cfg = ErrorConfig()
    with_iron = err.draw_triad_truth(spec, 200, seed=2, triad="mag", cfg=cfg, magnetometer=True)
    without = err.draw_triad_truth(spec, 200, seed=2, triad="mag", cfg=cfg.but(sensor_iron=False), magnetometer=True)
    assert np.allclose(with_iron.soft_iron, np.swapaxes(with_iron.soft_iron, 1, 2))  # soft iron is symmetric
    # (A + Aᵀ)/2 of iid N(0, σ²): diagonal σ, off-diagonal σ/√2 → rms over the 9 elements σ·√(2/3)
    assert with_iron.soft_iron.std() == pytest.approx(cfg.soft_iron * np.sqrt(2 / 3), rel=0.1)
    assert (with_iron.b0 - without.b0).std() == pytest.approx(cfg.hard_iron_ut, rel=0.1)  # S·h, S ≈ I
    S_sensor = without.S
    assert np.allclose(with_iron.S, S_sensor @ (np.eye(3) + with_iron.soft_iron))


def test_bias_random_walk_grows_with_square_root_of_time():
    density, dt = 2e-4, 0.01
    rw = err.random_walk(1000, (4000,), dt, density, np.random.default_rng(0))
    for k in (100, 400, 999):
        expected = density * np.sqrt(k * dt)
        assert rw[k].std() == pytest.approx(expected, rel=0.06)  # 4000 paths: std error ~1.1 %
    assert abs(rw[999].mean()) < 4 * density * np.sqrt(999 * dt) / np.sqrt(4000)


def test_gauss_markov_bias_has_its_std_and_correlation_time():
    sigma, tau, dt = 0.01, 2.0, 0.02
    x = err.gauss_markov(2000, (2000,), dt, sigma, tau, np.random.default_rng(1))
    assert x[0].std() == pytest.approx(sigma, rel=0.05)  # stationary from the first sample
    assert x[-1].std() == pytest.approx(sigma, rel=0.05)
    lag = int(tau / dt)
    corr = np.mean(x[:-lag] * x[lag:]) / sigma**2
    assert corr == pytest.approx(np.exp(-1), abs=0.03)


def test_gauss_markov_allan_peak_constant():
    # Allan deviation of a unit Gauss–Markov process with τ = 1, from its autocorrelation e^{-|u|}.
    def avar(T):
        var = 2 / T**2 * quad(lambda u: (T - u) * np.exp(-u), 0, T)[0]
        cov = 1 / T**2 * quad(lambda u: (T - abs(u - T)) * np.exp(-u), 0, 2 * T)[0]
        return var - cov

    Ts = np.linspace(1.0, 3.0, 81)
    adev = np.sqrt([avar(T) for T in Ts])
    assert adev.max() == pytest.approx(err.GM_ALLAN_PEAK, abs=1e-3)
    assert Ts[np.argmax(adev)] == pytest.approx(1.9, abs=0.05)


def test_warm_up_moves_the_bias_by_its_temperature_coefficient():
    cfg = ErrorConfig().but(bias_drift=False, on_before_max_s=0.0)
    rec = synthesize_recording(static_pose(seconds=60.0), 60.0, 50.0, seed=5, errors=cfg)
    temp = rec.extras["truth_temp"]
    assert np.all(temp[-1] > temp[0])  # switched on at the start: every node warms up
    tc = err.draw_triad_truth(get_part("icm20602").gyr, 6, 5, "gyr", cfg).tempco
    db = rec.extras["truth_bias_gyr"][-1] - rec.extras["truth_bias_gyr"][0]
    assert np.allclose(db, tc * (temp[-1] - temp[0])[:, None], atol=1e-12)
    assert np.abs(rec.temp - temp).max() < 0.3  # the temperature reading: noise 0.05 °C + LSB


def test_synthesis_is_deterministic_by_seed():
    m = lively(seconds=2.0)
    a = synthesize_recording(m, 2.0, 100.0, seed=11, environment="indoor+magnet")
    b = synthesize_recording(m, 2.0, 100.0, seed=11, environment="indoor+magnet")
    c = synthesize_recording(m, 2.0, 100.0, seed=12, environment="indoor+magnet")
    for name in ("acc", "gyr", "mag", "t_ns", "temp"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True)
        assert not np.array_equal(getattr(a, name), getattr(c, name), equal_nan=True)
    assert np.array_equal(a.extras["truth_field_world"], b.extras["truth_field_world"])


def test_switching_one_error_off_leaves_the_others_unchanged():
    m = lively(seconds=2.0)
    full = synthesize_recording(m, 2.0, 100.0, seed=4)
    quiet = synthesize_recording(m, 2.0, 100.0, seed=4, errors=ErrorConfig().but(white_noise=False))
    for triad in TRIADS:
        assert np.array_equal(full.extras[f"truth_S_{triad}"], quiet.extras[f"truth_S_{triad}"])
        assert np.array_equal(full.extras[f"truth_bias_{triad}"], quiet.extras[f"truth_bias_{triad}"])
    assert np.array_equal(full.t_ns, quiet.t_ns)


def test_timestamps_carry_clock_error_and_jitter_over_a_true_grid():
    cfg = ErrorConfig(severity=1.0, jitter_s=50e-6)
    rec = synthesize_recording(lively(seconds=10.0), 10.0, 1000.0, seed=9, errors=cfg)
    t_true = rec.extras["truth_t_true_ns"]
    assert np.array_equal(t_true, np.rint(np.arange(rec.n_samples) * 1e6).astype(np.int64))
    assert np.all(np.diff(rec.t_ns) > 0)
    ppm = rec.meta["clock_ppm"]
    dev = rec.t_ns - t_true * (1 + ppm * 1e-6)
    assert dev.std() * 1e-9 == pytest.approx(50e-6, rel=0.05)  # jitter σ (truncated at ±0.3 sample)
    assert np.abs(dev).max() <= 0.3e6 + 1
