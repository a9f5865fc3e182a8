"""Rotations: quaternion algebra, exp/log maps and intrinsic Euler angles (checked against scipy).

Tolerances: round trips in float64 lose a few ulp per operation; 1e-9 rad leaves room for the
sqrt/atan2 conditioning near 0 and π, and is still far below any physical meaning (1e-9 rad ≈ 6e-8°).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from rotation_strategies import quaternion_batches, rotvecs, unit_quaternions
from scipy.spatial.transform import Rotation

from imocap.core import rotations as rot

TOL = 1e-9
TAIT_BRYAN = ["".join(p) for p in itertools.permutations("XYZ")]
PROPER = [a + b + a for a in "XYZ" for b in "XYZ" if a != b]
ORDERS = TAIT_BRYAN + PROPER


def to_scipy(q):
    return Rotation.from_quat(np.asarray(q)[..., [1, 2, 3, 0]])


def wrap(a):
    return np.angle(np.exp(1j * np.asarray(a)))


# --- quaternion basics (the lead's functions) ------------------------------------------------------


@given(unit_quaternions(), st.lists(st.floats(-10, 10), min_size=3, max_size=3))
def test_rotate_matches_matrix_and_scipy(q, v):
    v = np.array(v)
    expected = to_scipy(q).apply(v)
    assert np.allclose(rot.rotate(q, v), expected, atol=1e-9)
    assert np.allclose(rot.to_matrix(q) @ v, expected, atol=1e-9)


@given(unit_quaternions(), unit_quaternions())
def test_product_composes_frames(q_ab, q_bc):
    """mul(q_a_from_b, q_b_from_c) maps c-vectors into a: the same as rotating twice."""
    v = np.array([0.3, -1.2, 0.7])
    assert np.allclose(rot.rotate(rot.mul(q_ab, q_bc), v), rot.rotate(q_ab, rot.rotate(q_bc, v)), atol=1e-12)


@given(unit_quaternions())
def test_conjugate_is_inverse(q):
    assert rot.angle(rot.mul(q, rot.conj(q))) < 1e-7  # angle() of identity: sqrt-limited near 0


@given(quaternion_batches())
def test_matrix_round_trip_keeps_rotation(q):
    q2 = rot.from_matrix(rot.to_matrix(q))
    assert q2.shape == q.shape
    assert np.all(q2[..., 0] >= 0)
    assert np.allclose(q2, rot.canonical(q), atol=TOL)


@given(rotvecs(np.pi))
def test_rotvec_round_trip_below_pi(v):
    assert np.allclose(rot.as_rotvec(rot.from_rotvec(v)), v, atol=TOL)


@given(unit_quaternions())
def test_rotvec_of_q_and_minus_q_agree(q):
    assert np.allclose(rot.as_rotvec(q), rot.as_rotvec(-q), atol=TOL)


def test_exp_log_inverse_and_half_angle():
    v = np.array([0.1, -0.4, 0.25])
    assert np.allclose(rot.log(rot.exp(v)), v, atol=1e-12)
    assert np.allclose(rot.log(rot.from_rotvec(2 * v)), v, atol=1e-12)


def test_rotvec_near_identity_is_linear():
    """Below 1e-6 rad the Taylor branch is used: exp-map then log-map returns the tiny vector."""
    for s in [1e-15, 1e-10, 1e-7, 1e-6, 2e-6]:
        v = s * np.array([0.6, -0.8, 0.0])
        assert np.allclose(rot.as_rotvec(rot.from_rotvec(v)), v, rtol=1e-9, atol=0)


@pytest.mark.parametrize("axis", [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, -2, 3]])
def test_180_degree_rotations_are_exact(axis):
    axis = np.array(axis, float) / np.linalg.norm(axis)
    q = rot.from_rotvec(np.pi * axis)
    R = rot.to_matrix(q)
    assert np.allclose(R @ axis, axis, atol=1e-12)
    assert np.isclose(np.trace(R), -1.0, atol=1e-12)
    assert np.isclose(rot.angle(rot.from_matrix(R)), np.pi, atol=1e-7)
    back = rot.as_rotvec(rot.from_matrix(R))
    assert np.isclose(np.linalg.norm(back), np.pi, atol=1e-7)
    assert np.isclose(abs(back @ axis), np.pi, atol=1e-7)  # ±axis·π: the same rotation


@given(unit_quaternions(), unit_quaternions())
def test_angle_between_is_geodesic_and_sign_blind(a, b):
    expected = (to_scipy(a).inv() * to_scipy(b)).magnitude()
    assert np.isclose(rot.angle_between(a, b), expected, atol=1e-7)
    assert np.isclose(rot.angle_between(a, -b), rot.angle_between(a, b), atol=1e-12)


@given(unit_quaternions(), unit_quaternions(), st.floats(0, 1))
def test_slerp_moves_at_constant_rate_on_short_arc(a, b, t):
    total = rot.angle_between(a, b)
    assume(total < np.pi - 1e-6)
    qt = rot.slerp(a, b, t)
    assert np.isclose(rot.angle_between(a, qt), t * total, atol=1e-7)
    assert np.isclose(rot.angle_between(qt, b), (1 - t) * total, atol=1e-7)


@given(st.lists(st.floats(-1, 1), min_size=3, max_size=3), st.lists(st.floats(-1, 1), min_size=3, max_size=3))
def test_from_two_vectors_aligns(a, b):
    a, b = np.array(a), np.array(b)
    assume(np.linalg.norm(a) > 0.1 and np.linalg.norm(b) > 0.1)
    q = rot.from_two_vectors(a, b)
    assert np.allclose(rot.rotate(q, a / np.linalg.norm(a)), b / np.linalg.norm(b), atol=1e-6)


def test_from_two_vectors_antiparallel_is_half_turn():
    a = np.array([0.0, 0.0, 1.0])
    q = rot.from_two_vectors(a, -a)
    assert np.allclose(rot.rotate(q, a), -a, atol=1e-12)
    assert np.isclose(rot.angle(q), np.pi, atol=1e-12)


def test_integrate_rate_recovers_relative_rate():
    q0 = rot.from_rotvec([0.2, -0.1, 0.4])
    w = np.array([0.5, -2.0, 1.0])
    q1 = rot.integrate_rate(q0, w, 0.01)
    assert np.allclose(rot.relative_rate(q0, q1, 0.01), w, atol=1e-9)


# --- Euler angles ---------------------------------------------------------------------------------


@pytest.mark.parametrize("order", ORDERS)
def test_from_euler_matches_scipy_intrinsic(order):
    rng = np.random.default_rng(1)
    ang = rng.uniform(-np.pi, np.pi, size=(200, 3))
    q = rot.from_euler(ang, order)
    expected = Rotation.from_euler(order, ang).as_quat()[:, [3, 0, 1, 2]]
    assert np.all(rot.angle_between(q, expected) < TOL)


@pytest.mark.parametrize("order", ORDERS)
def test_as_euler_matches_scipy_away_from_gimbal_lock(order):
    rng = np.random.default_rng(2)
    q = rot.normalize(rng.normal(size=(500, 4)))
    ours = rot.as_euler(q, order)
    theirs = to_scipy(q).as_euler(order)
    assert np.all(np.abs(wrap(ours - theirs)) < TOL)


@settings(max_examples=200)
@given(quaternion_batches(), st.sampled_from(ORDERS))
def test_euler_round_trip_any_batch_shape(q, order):
    e = rot.as_euler(q, order)
    assert e.shape == (*q.shape[:-1], 3)
    assert np.all(rot.angle_between(rot.from_euler(e, order), q) < 1e-7)


@settings(max_examples=200)
@given(unit_quaternions(), st.sampled_from(ORDERS))
def test_euler_of_q_and_minus_q_agree(q, order):
    assert np.allclose(wrap(rot.as_euler(q, order) - rot.as_euler(-q, order)), 0.0, atol=1e-6)


@settings(max_examples=200)
@given(st.sampled_from(ORDERS), st.floats(-np.pi, np.pi), st.floats(-np.pi, np.pi), st.booleans())
def test_gimbal_lock_sets_first_angle_zero_and_reconstructs(order, a, c, upper):
    """At gimbal lock only a ± c is defined: we return first angle 0, third absorbs, and q is reproduced."""
    proper = order[0] == order[2]
    b = (np.pi if upper else 0.0) if proper else (np.pi / 2 if upper else -np.pi / 2)
    q = rot.from_euler([a, b, c], order)
    e = rot.as_euler(q, order)
    assert e[0] == 0.0
    assert np.isclose(e[1], b, atol=1e-7)
    assert rot.angle_between(rot.from_euler(e, order), q) < 1e-7


@pytest.mark.parametrize("order", TAIT_BRYAN)
def test_near_gimbal_lock_still_reconstructs(order):
    """Within 1e-6..1e-9 rad of lock the first angle is ill-conditioned; the residual keeps q exact."""
    for eps in [1e-6, 1e-8, 1e-9, 1e-11]:
        q = rot.from_euler([0.7, np.pi / 2 - eps, -0.4], order)
        assert rot.angle_between(rot.from_euler(rot.as_euler(q, order), order), q) < 1e-7


def test_euler_ranges():
    rng = np.random.default_rng(3)
    q = rot.normalize(rng.normal(size=(2000, 4)))
    tb = rot.as_euler(q, "ZYX")
    assert np.all(np.abs(tb[:, 1]) <= np.pi / 2 + 1e-12)
    pr = rot.as_euler(q, "YXY")
    assert np.all((pr[:, 1] >= 0) & (pr[:, 1] <= np.pi + 1e-12))
    assert np.all(np.abs(tb[:, [0, 2]]) <= np.pi + 1e-12)


def test_isb_shoulder_yxy_reads_elevation():
    """ISB shoulder (Wu 2005): Y–X–Y = plane of elevation, elevation, axial rotation; 60° about x is elevation 60°."""
    q = rot.from_rotvec([np.deg2rad(60.0), 0.0, 0.0])
    pe, el, ax = np.rad2deg(rot.as_euler(q, "YXY"))
    assert np.isclose(el, 60.0, atol=1e-9)
    assert np.isclose(pe + ax, 0.0, atol=1e-9)


@pytest.mark.parametrize("bad", ["xyz", "XXY", "XY", "ABC", "XYZZ"])
def test_bad_euler_order_says_what_to_use(bad):
    with pytest.raises(ValueError, match="upper-case|consecutive"):
        rot.from_euler([0.0, 0.0, 0.0], bad)


def test_cross_equals_numpy_cross_and_rotate_equals_matrix_product():
    rng = np.random.default_rng(0)
    q = rot.normalize(rng.normal(size=(50, 7, 4)))
    v = rng.normal(size=(50, 7, 3))
    assert np.abs(rot.cross(q[..., 1:], v) - np.cross(q[..., 1:], v)).max() < 1e-15
    assert np.abs(rot.rotate(q, v) - (rot.to_matrix(q) @ v[..., None])[..., 0]).max() < 1e-14
