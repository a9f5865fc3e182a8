"""Magnetic environment: Earth field with dip, dipole physics, indoor variation, experiment-4 disturbances."""

import numpy as np
import pytest
from sim_motions import lively, static_pose

from imocap.core import rotations as rot
from imocap.core.sim import EarthField, ErrorConfig, synthesize_recording
from imocap.core.sim.magnetic import (
    MU0_4PI,
    IndoorField,
    dipole_field,
    experiment4_events,
    induced_sphere_field,
    make_environment,
)


def test_homogeneous_magnetometer_has_constant_norm_and_the_configured_dip():
    earth = EarthField(intensity_ut=45.0, dip_deg=60.0, declination_deg=10.0)
    rec = synthesize_recording(lively(seconds=5.0), 5.0, 500.0, errors=False, earth=earth, mag_rate_hz=500.0)
    norm = np.linalg.norm(rec.mag, axis=-1)
    assert np.abs(norm - 45.0).max() < 1e-9
    m_world = rot.rotate(rec.q_world_from_sensor, rec.mag)
    dip = np.rad2deg(np.arcsin(-m_world[..., 2] / norm))
    assert np.abs(dip - 60.0).max() < 1e-7
    decl = np.rad2deg(np.arctan2(m_world[..., 0], m_world[..., 1]))
    assert np.abs(decl - 10.0).max() < 1e-7


def test_static_sensor_sees_gravity_and_field_at_90_plus_dip():
    # Without knowing the orientation: angle(acc, mag) = 90° + dip for a sensor at rest.
    rec = synthesize_recording(static_pose(), 2.0, 100.0, errors=False)
    a, m = rec.acc, rec.mag
    cos = np.sum(a * m, -1) / np.linalg.norm(a, axis=-1) / np.linalg.norm(m, axis=-1)
    assert np.abs(np.rad2deg(np.arccos(cos)) - (90.0 + EarthField().dip_deg)).max() < 1e-7


def test_homogeneous_norm_is_constant_within_the_noise_with_errors():
    cfg = ErrorConfig.none().but(white_noise=True, quantisation=True)
    rec = synthesize_recording(lively(seconds=5.0), 5.0, 500.0, errors=cfg)
    norm = np.linalg.norm(rec.mag, axis=-1)
    norm = norm[~np.isnan(norm)]
    # MMC3416: 0.15 µT rms per axis, LSB 0.049 µT → σ(|m|) ≈ √(0.15² + 0.049²/12)
    assert norm.std() == pytest.approx(np.sqrt(0.15**2 + 0.0488**2 / 12), rel=0.1)
    assert abs(norm.mean() - EarthField().intensity_ut) < 0.01


def test_dipole_field_falls_with_the_cube_of_distance_and_is_twice_as_strong_on_axis():
    m = np.array([0.0, 0.0, 2.0])  # A·m²
    axial = dipole_field(np.array([[0, 0, 0.1], [0, 0, 0.2]]), m)
    equatorial = dipole_field(np.array([0.1, 0, 0]), m)
    assert axial[0, 2] == pytest.approx(MU0_4PI * 2 * 2.0 / 0.1**3)  # 400 µT at 10 cm
    assert axial[0, 2] / axial[1, 2] == pytest.approx(8.0)
    assert equatorial[2] == pytest.approx(-0.5 * axial[0, 2])


def test_dipole_field_is_divergence_and_curl_free():
    rng = np.random.default_rng(0)
    m = rng.normal(size=3)
    p = rng.normal(size=(20, 3)) * 0.3 + [0, 0, 0.5]
    h = 1e-5
    J = np.stack([(dipole_field(p + h * e, m) - dipole_field(p - h * e, m)) / (2 * h) for e in np.eye(3)], -1)
    scale = np.abs(J).max()
    assert np.abs(np.trace(J, axis1=1, axis2=2)).max() < 1e-6 * scale  # ∇·B = 0
    assert np.abs(J - np.swapaxes(J, 1, 2)).max() < 1e-6 * scale  # ∇×B = 0 (symmetric Jacobian)


def test_ferrous_sphere_disturbance_is_linear_in_the_ambient_field():
    r = np.array([[0.0, 0.0, 0.08], [0.05, 0.02, -0.07]])
    b = np.array([20.0, 5.0, -40.0])
    d1 = induced_sphere_field(r, np.full(2, 0.031), b)
    d2 = induced_sphere_field(r, np.full(2, 0.031), 2.5 * b)
    assert np.allclose(d2, 2.5 * d1)  # soft iron: it scales with the field it sits in
    # At 8 cm the thesis' 5 cm block changes the local field by tens of percent at most.
    assert np.linalg.norm(d1[0]) / np.linalg.norm(b) < 0.2


def test_indoor_field_varies_along_a_corridor_walk_within_indoor_range():
    env = make_environment("indoor", 60.0, 1, seed=3)
    y = np.arange(0.0, 60.0, 0.02)
    for height, min_spread in ((0.3, 15.0), (1.0, 5.0)):
        pos = np.stack([0 * y, y, 0 * y + height], -1)[:, None]
        norm = np.linalg.norm(env.field(pos, y / 1.4, static_rate_hz=None)[:, 0], axis=-1)
        assert np.ptp(norm) > min_spread  # the field changes along the walk (µT)
        assert 5.0 < norm.min() and norm.max() < 120.0  # thesis §4.6 saw 25–88 µT indoors
    # Closer to the floor's steel the disturbance is stronger.
    lo = env.field(np.stack([0 * y, y, 0 * y + 0.3], -1)[:, None], y)[:, 0]
    hi = env.field(np.stack([0 * y, y, 0 * y + 1.6], -1)[:, None], y)[:, 0]
    e = EarthField().vector
    assert np.std(lo - e) > 3 * np.std(hi - e)


def test_indoor_field_is_deterministic_smooth_and_seed_dependent():
    p = np.stack([np.linspace(0, 5, 5001), np.zeros(5001), np.full(5001, 0.5)], -1)[:, None]
    f = IndoorField(seed=1)
    a = f.field(p, np.zeros(5001), EarthField().vector)
    assert np.array_equal(a, IndoorField(seed=1).field(p, np.zeros(5001), EarthField().vector))
    assert not np.allclose(a, IndoorField(seed=2).field(p, np.zeros(5001), EarthField().vector))
    assert np.abs(np.diff(a, axis=0)).max() < 0.2  # 1 mm steps: no jumps (µT)


def test_reduced_rate_static_field_matches_full_evaluation():
    env = make_environment("indoor", 10.0, 6, seed=0)
    rec = synthesize_recording(lively(seconds=3.0), 3.0, 1000.0, errors=False, environment=env)
    pos, t = rec.extras["truth_pos_world"], np.arange(rec.n_samples) / 1000.0
    full = env.field(pos, t, static_rate_hz=None)
    assert np.abs(rec.extras["truth_field_world"] - full).max() < 0.01  # µT, below the 0.15 µT noise


def test_magnet_events_peak_within_the_thesis_range():
    events = experiment4_events(60.0, 6, seed=0)
    assert {e.kind for e in events} == {"ferrous", "magnet"}
    rec = synthesize_recording(static_pose(seconds=60.0), 60.0, 100.0, errors=False, environment="magnet")
    field = rec.extras["truth_field_world"]
    e = EarthField().vector
    t = np.arange(rec.n_samples) / 100.0
    for ev in rec.meta["environment"]["sources"]:
        window = np.abs(t - ev["t_center_s"]) <= 0.5 * ev["duration_s"]
        dist = np.linalg.norm(field[window, ev["sensor"]] - e, axis=-1)
        outside = np.linalg.norm(field[~window, ev["sensor"]] - e, axis=-1)
        if ev["kind"] == "magnet":
            assert 95.0 < dist.max() < 510.0  # 100–500 µT (thesis §4.6), sampled near the peak
        else:
            assert 0.025 * 48.6 < dist.max() < 0.3 * 48.6  # 3–28 % of the Earth field: a "slight change"
        assert dist.max() > 10 * np.percentile(outside, 50)


def test_unknown_environment_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown magnetic environment 'moon'.*homogeneous"):
        make_environment("moon", 1.0, 1)
