"""Swing–twist (s1, s2, τ) of thesis §6.4.1: round trips, the printed closed forms, and edge cases."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from rotation_strategies import quaternion_batches, unit_quaternions

from imocap.core import rotations as rot
from imocap.core import swing_twist as sw

AXES = ["x", "y", "z"]
ORDERS = ["twist_swing", "swing_twist"]
TOL = 1e-9


@settings(max_examples=300)
@given(quaternion_batches(), st.sampled_from(AXES), st.sampled_from(ORDERS))
def test_quaternion_round_trip(q, axis, order):
    p = sw.to_swing_twist(q, axis, order)
    assert p.shape == (*q.shape[:-1], 3)
    assert np.all(rot.angle_between(sw.from_swing_twist(p, axis, order), q) < 1e-7)


@settings(max_examples=300)
@given(st.floats(-3.1, 3.1), st.floats(-2.2, 2.2), st.floats(-2.2, 2.2), st.sampled_from(AXES), st.sampled_from(ORDERS))
def test_parameter_round_trip_inside_pi(tau, s1, s2, axis, order):
    assume(np.hypot(s1, s2) < np.pi - 1e-3)
    p = np.array([s1, s2, tau])
    assert np.allclose(sw.to_swing_twist(sw.from_swing_twist(p, axis, order), axis, order), p, atol=TOL)


@given(unit_quaternions(), st.sampled_from(AXES), st.sampled_from(ORDERS))
def test_q_and_minus_q_have_the_same_parameters(q, axis, order):
    assume(rot.angle(q) < np.pi - 1e-6)  # a half turn is ±π·axis in any exp-map: inherently two-valued
    assert np.allclose(sw.to_swing_twist(q, axis, order), sw.to_swing_twist(-q, axis, order), atol=TOL)


@given(unit_quaternions(), st.sampled_from(AXES), st.sampled_from(ORDERS))
def test_swing_axis_is_perpendicular_and_product_is_q(q, axis, order):
    swing, twist = sw.decompose(q, axis, order)
    k = "xyz".index(axis)
    assert abs(swing[1 + k]) < 1e-12
    assert np.allclose(np.delete(twist[1:], k), 0.0)
    recomposed = rot.mul(twist, swing) if order == "twist_swing" else rot.mul(swing, twist)
    assert rot.angle_between(recomposed, q) < 1e-7


@given(unit_quaternions())
def test_matches_thesis_closed_forms(q):
    assume(abs(q[0]) > 1e-6 and np.hypot(q[0], q[2]) > 1e-6)
    assert np.allclose(sw.to_swing_twist(q, "y"), sw.thesis_closed_form(q), atol=1e-8)


@given(unit_quaternions())
def test_thesis_closed_forms_are_sign_invariant(q):
    """The printed formulas are quadratic in q (τ via the ratio s_y/c_y): q and −q give the same values."""
    assume(abs(q[0]) > 1e-6 and np.hypot(q[0], q[2]) > 1e-6)
    assert np.allclose(sw.thesis_closed_form(q), sw.thesis_closed_form(-q), atol=1e-12)


def test_swing_twist_orders_share_the_twist_angle():
    rng = np.random.default_rng(0)
    q = rot.normalize(rng.normal(size=(200, 4)))
    a = sw.to_swing_twist(q, "y", "twist_swing")
    b = sw.to_swing_twist(q, "y", "swing_twist")
    assert np.allclose(a[:, 2], b[:, 2], atol=TOL)
    assert np.allclose(np.linalg.norm(a[:, :2], axis=-1), np.linalg.norm(b[:, :2], axis=-1), atol=TOL)


def test_pure_twist_and_pure_swing():
    q = rot.from_rotvec([0.0, 0.7, 0.0])
    assert np.allclose(sw.to_swing_twist(q, "y"), [0.0, 0.0, 0.7], atol=1e-12)
    q = rot.from_rotvec([0.3, 0.0, -0.5])
    assert np.allclose(sw.to_swing_twist(q, "y"), [0.3, -0.5, 0.0], atol=1e-12)


def test_swing_twist_order_places_the_limb_axis():
    """With q = swing ⊗ twist the swing alone carries the limb axis (y) where q carries it."""
    q = rot.from_rotvec([0.5, 1.0, -0.7])
    swing, _ = sw.decompose(q, "y", "swing_twist")
    y = np.array([0.0, 1.0, 0.0])
    assert np.allclose(rot.rotate(swing, y), rot.rotate(q, y), atol=1e-12)


def test_near_identity_is_linear():
    for s in [1e-12, 1e-8, 1e-5]:
        v = s * np.array([0.3, -0.5, 0.8])
        got = sw.to_swing_twist(rot.from_rotvec(v), "y")
        assert np.allclose(got, [v[0], v[2], v[1]], rtol=0, atol=10 * s**2)  # exact to first order


@pytest.mark.parametrize("axis", AXES)
def test_180_degree_swing_has_no_twist(axis):
    """Singular case: a half turn about an axis perpendicular to the twist axis leaves τ undefined → 0."""
    k = "xyz".index(axis)
    perp = np.eye(3)[(k + 1) % 3]
    q = rot.from_rotvec(np.pi * perp)
    p = sw.to_swing_twist(q, axis)
    assert p[2] == 0.0
    assert np.isclose(np.linalg.norm(p[:2]), np.pi, atol=1e-12)
    assert rot.angle_between(sw.from_swing_twist(p, axis), q) < 1e-7


def test_180_degree_twist():
    q = rot.from_rotvec([0.0, np.pi, 0.0])
    p = sw.to_swing_twist(q, "y")
    assert np.isclose(abs(p[2]), np.pi, atol=1e-12)
    assert np.allclose(p[:2], 0.0, atol=1e-12)


def test_bad_axis_says_which_to_use():
    with pytest.raises(ValueError, match="'x', 'y' or 'z'"):
        sw.to_swing_twist(rot.identity(), "w")
