"""The rotation curve behind every synthetic gyroscope: through the keyframes, C², exact derivatives."""

import numpy as np
import pytest

from imocap.core import rotations as rot
from imocap.core.sim.rotation_spline import RotationSpline

FM = 60.0


def _wobbly_keys(n: int = 300) -> np.ndarray:
    t = np.arange(n) / FM
    rv = np.stack([0.8 * np.sin(2 * np.pi * 0.7 * t), 0.5 * np.cos(2 * np.pi * 1.3 * t) + 0.2, 3.0 * t], -1)
    return rot.from_rotvec(rv)  # heading turns through several full turns


def test_spline_passes_through_every_keyframe():
    q = _wobbly_keys()
    sp = RotationSpline.fit(q, 1 / FM)
    err = rot.angle_between(sp.orientation(np.arange(len(q)) / FM), q)
    assert err.max() < 1e-9  # fit tolerance is 1e-10 rad


def test_keyframe_sign_flips_do_not_matter():
    q = _wobbly_keys()
    flipped = q * np.where(np.arange(len(q)) % 2, -1.0, 1.0)[:, None]
    a = RotationSpline.fit(q, 1 / FM).evaluate(np.linspace(0, 4.9, 777))
    b = RotationSpline.fit(flipped, 1 / FM).evaluate(np.linspace(0, 4.9, 777))
    assert rot.angle_between(a[0], b[0]).max() < 1e-9
    assert np.abs(a[1] - b[1]).max() < 1e-7


def test_constant_rate_rotation_is_reproduced_exactly():
    axis = np.array([0.3, -0.5, 0.81])
    axis /= np.linalg.norm(axis)
    rate = 2.5  # rad/s
    q = rot.from_rotvec(axis * rate * (np.arange(120) / FM)[:, None])
    q, w, a = RotationSpline.fit(q, 1 / FM).evaluate(np.linspace(0.0, 119 / FM, 1001))
    assert np.abs(w - rate * axis).max() < 1e-9  # a uniform rotation has constant body rate
    assert np.abs(a).max() < 1e-7  # and no angular acceleration


def test_rate_is_the_derivative_of_orientation():
    sp = RotationSpline.fit(_wobbly_keys(), 1 / FM)
    t = np.linspace(0.05, 4.9, 2000)
    h = 1e-6
    q, w, _ = sp.evaluate(t)
    w_fd = rot.as_rotvec(rot.mul(rot.conj(sp.orientation(t - h)), sp.orientation(t + h))) / (2 * h)
    assert np.abs(w_fd - w).max() < 1e-6 * np.abs(w).max()


def test_angular_acceleration_is_the_derivative_of_rate():
    sp = RotationSpline.fit(_wobbly_keys(), 1 / FM)
    t = np.linspace(0.05, 4.9, 2000)
    h = 1e-6
    _, _, a = sp.evaluate(t)
    a_fd = (sp.evaluate(t + h)[1] - sp.evaluate(t - h)[1]) / (2 * h)
    # α is piecewise smooth with kinks at the knots: the finite difference is exact to ~h·jerk there.
    assert np.abs(a_fd - a).max() < 1e-4 * np.abs(a).max()


def test_rate_and_acceleration_are_continuous_across_knots():
    sp = RotationSpline.fit(_wobbly_keys(), 1 / FM)
    knots = np.arange(2, 290) / FM
    eps = 1e-9
    _, w0, a0 = sp.evaluate(knots - eps)
    _, w1, a1 = sp.evaluate(knots + eps)
    assert np.abs(w1 - w0).max() < 1e-6  # C¹ and C²: no steps in gyro or in tangential acceleration
    assert np.abs(a1 - a0).max() < 1e-4


def test_batched_keyframes_evaluate_like_single_ones():
    q = _wobbly_keys()
    q2 = rot.mul(q, rot.from_rotvec([0.1, 0.2, 0.3]))
    t = np.linspace(0, 4.9, 333)
    single = RotationSpline.fit(q2, 1 / FM).evaluate(t)
    batch = RotationSpline.fit(np.stack([q, q2], 1), 1 / FM).evaluate(t)
    assert batch[0].shape == (333, 2, 4)
    assert np.abs(batch[1][:, 1] - single[1]).max() < 1e-9


def test_too_few_keyframes_is_a_clear_error():
    with pytest.raises(ValueError, match="at least 2 keyframes"):
        RotationSpline.fit(rot.identity((1,)), 0.01)
