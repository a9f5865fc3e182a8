"""Thesis 6-parameter / 3-parameter orientation forms (eq. 7.3, App. A) and Zhou's 6D form."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from rotation_strategies import quaternion_batches, unit_quaternions

from imocap.core import representations as rep
from imocap.core import rotations as rot

TOL = 1e-9  # float64 round trip through sqrt/eigh: a few 1e-15, generous margin


@settings(max_examples=300)
@given(quaternion_batches())
def test_6param_round_trip_away_from_indeterminate_case(q):
    R = rot.to_matrix(q)
    assume(np.all(np.abs(R[..., 2, 0]) < 1 - 1e-6))
    p6 = rep.to_6param(q)
    assert p6.shape == (*q.shape[:-1], 6)
    assert np.allclose(rep.from_6param(p6), R, atol=TOL)


@given(unit_quaternions())
def test_6param_elements_are_the_thesis_matrix_entries(q):
    R = rot.to_matrix(q)
    r = lambda i, j: R[i - 1, j - 1]  # noqa: E731 — thesis indices are 1-based
    assert np.allclose(rep.to_6param(q), [r(1, 1), r(2, 1), r(3, 1), r(3, 2), r(3, 3), r(2, 2)])


@given(unit_quaternions())
def test_cofactor_identities_used_for_appendix_a(q):
    """A.1a–c hold; A.1d as printed does not, r12 = r23 r31 − r21 r33 does (our correction)."""
    R = rot.to_matrix(q)
    r = lambda i, j: R[i - 1, j - 1]  # noqa: E731
    assert np.isclose(r(2, 1) * r(3, 2) - r(3, 1) * r(2, 2), r(1, 3), atol=1e-12)
    assert np.isclose(r(1, 1) * r(3, 2) - r(3, 1) * r(1, 2), -r(2, 3), atol=1e-12)
    assert np.isclose(r(1, 1) * r(2, 2) - r(2, 1) * r(1, 2), r(3, 3), atol=1e-12)
    assert np.isclose(r(2, 3) * r(3, 1) - r(2, 1) * r(3, 3), r(1, 2), atol=1e-12)


def test_printed_a1d_is_not_an_identity():
    q = rot.from_euler([0.3, 0.4, 0.5], "ZYX")
    R = rot.to_matrix(q)
    r = lambda i, j: R[i - 1, j - 1]  # noqa: E731
    assert abs((r(3, 1) * r(2, 3) - r(2, 1) * r(2, 2)) - r(3, 2)) > 0.1


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("alpha", np.linspace(-np.pi, np.pi, 13))
def test_indeterminate_case_reproduces_parameters_and_picks_r12_nonnegative(sign, alpha):
    """|r31| = 1 (pitch ∓90°): the six numbers admit two rotations; we return a valid one with r12 ≥ 0."""
    q = rot.from_euler([alpha, -sign * np.pi / 2, 0.4], "ZYX")
    R = rot.to_matrix(q)
    assert np.isclose(R[2, 0], sign, atol=1e-12)
    p6 = rep.to_6param(R)
    R2 = rep.from_6param(p6)
    assert np.allclose(R2 @ R2.T, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(R2), 1.0, atol=1e-12)
    assert np.allclose(rep.to_6param(R2), p6, atol=1e-12)
    assert R2[0, 1] >= -1e-12
    if R[0, 1] >= 1e-9:  # the convention's own solution comes back exactly
        assert np.allclose(R2, R, atol=1e-9)


def test_near_indeterminate_case_is_still_exact():
    for eps in [1e-4, 1e-6, 1e-8]:
        q = rot.from_euler([2.5, np.pi / 2 - eps, -2.0], "ZYX")
        R = rot.to_matrix(q)
        assert np.allclose(rep.from_6param(rep.to_6param(R)), R, atol=1e-6)


def test_6param_tolerates_noise_and_returns_a_rotation():
    rng = np.random.default_rng(0)
    q = rot.normalize(rng.normal(size=(500, 4)))
    R = rot.to_matrix(q)
    noisy = rep.to_6param(R) + rng.normal(scale=1e-3, size=(500, 6))
    R2 = rep.from_6param(noisy)
    assert np.allclose(R2 @ np.swapaxes(R2, -1, -2), np.eye(3), atol=1e-12)
    # a 1e-3 perturbation moves the rotation by ~1e-3 rad; allow 10× for ill-conditioned draws near |r31|=1
    err = rot.angle_between(rot.from_matrix(R2), q)
    assert np.median(err) < 3e-3


@given(unit_quaternions())
def test_ypr_from_6param_matches_zyx_euler(q):
    R = rot.to_matrix(q)
    assume(abs(R[2, 0]) < 1 - 1e-6)
    diff = rep.ypr_from_6param(rep.to_6param(q)) - rot.as_euler(q, "ZYX")
    assert np.allclose(np.angle(np.exp(1j * diff)), 0, atol=1e-6)  # angles agree modulo 2π (±π are one angle)


@given(unit_quaternions(), st.floats(-np.pi, np.pi))
def test_3param_ignores_heading(q, yaw):
    """Turning the world about up (a magnetic yaw error) leaves the 3-parameter form unchanged."""
    q_yawed = rot.mul(rot.from_rotvec([0.0, 0.0, yaw]), q)
    assert np.allclose(rep.to_3param(q_yawed), rep.to_3param(q), atol=1e-12)


@given(unit_quaternions())
def test_3param_is_up_in_the_sensor_frame(q):
    """Row 3 of R_world_from_sensor is world up seen in the sensor: the direction a static accelerometer reads."""
    up_in_sensor = rot.rotate(rot.conj(q), [0.0, 0.0, 1.0])
    assert np.allclose(rep.to_3param(q), up_in_sensor, atol=1e-12)
    assert np.allclose(rep.to_6param(q)[list(rep.THREE_PARAM_INDEX)], rep.to_3param(q), atol=0)


@settings(max_examples=200)
@given(quaternion_batches(), st.floats(-3.0, 3.0))
def test_3param_inverse_keeps_pitch_roll_and_sets_yaw(q, yaw):
    R = rot.to_matrix(q)
    assume(np.all(np.abs(R[..., 2, 0]) < 1 - 1e-6))
    p3 = rep.to_3param(q)
    R2 = rep.from_3param(p3, yaw=yaw)
    assert np.allclose(rep.to_3param(R2), p3, atol=TOL)
    assert np.allclose(rot.as_euler(rot.from_matrix(R2), "ZYX")[..., 0], yaw, atol=1e-9)


def test_3param_inverse_at_vertical_pitch():
    R = rep.from_3param(np.array([1.0, 0.0, 0.0]))
    assert np.allclose(R[2], [1.0, 0.0, 0.0], atol=1e-12)
    assert np.isclose(np.linalg.det(R), 1.0)


@settings(max_examples=300)
@given(quaternion_batches())
def test_6d_round_trip(q):
    R = rot.to_matrix(q)
    d6 = rep.to_6d(q)
    assert d6.shape == (*q.shape[:-1], 6)
    assert np.allclose(rep.from_6d(d6), R, atol=TOL)


def test_6d_gram_schmidt_orthonormalises_any_input():
    rng = np.random.default_rng(1)
    d6 = rng.normal(size=(100, 6))
    R = rep.from_6d(d6)
    assert np.allclose(R @ np.swapaxes(R, -1, -2), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(R), 1.0, atol=1e-12)
    # first column keeps the direction of the first half
    assert np.allclose(R[..., :, 0], d6[:, :3] / np.linalg.norm(d6[:, :3], axis=-1, keepdims=True))


def test_6d_rejects_parallel_halves():
    with pytest.raises(ValueError, match="parallel"):
        rep.from_6d(np.array([1.0, 0, 0, 2.0, 0, 0]))


def test_180_degree_rotations_in_all_forms():
    for axis in np.eye(3):
        q = rot.from_rotvec(np.pi * axis)
        R = rot.to_matrix(q)
        assert np.allclose(rep.from_6d(rep.to_6d(q)), R, atol=1e-12)
        assert np.allclose(rep.from_6param(rep.to_6param(q)), R, atol=1e-12)
