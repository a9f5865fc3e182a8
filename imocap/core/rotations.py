"""Rotations: quaternions, matrices and exponential maps, vectorised over leading dimensions.

Convention (docs/conventions.md): quaternions are ``[w, x, y, z]``, Hamilton product, unit
norm. ``q_a_from_b`` maps a vector expressed in frame b into frame a:
``v_a = rotate(q_a_from_b, v_b)``, and ``q_a_from_c = mul(q_a_from_b, q_b_from_c)``.
Rotation matrices follow the same reading: ``v_a = R_a_from_b @ v_b``. Exponential maps
(rotation vectors) are axis × angle in radians.

Every function accepts arrays with any number of leading batch dimensions ``[...]`` and
broadcasts them where two inputs are combined.
"""

from __future__ import annotations

import numpy as np

_EPS = 1e-12

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def identity(shape: tuple[int, ...] = ()) -> np.ndarray:
    """Identity quaternions of batch shape ``shape``. Returns [*shape, 4]."""
    q = np.zeros((*shape, 4))
    q[..., 0] = 1.0
    return q


def normalize(q: np.ndarray) -> np.ndarray:
    """Unit quaternion(s) [..., 4]; a zero quaternion becomes the identity."""
    q = np.asarray(q, dtype=float)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    out = np.where(n > _EPS, q / np.maximum(n, _EPS), IDENTITY)
    return out


def canonical(q: np.ndarray) -> np.ndarray:
    """The same rotation with w ≥ 0 (q and -q are one rotation). [..., 4] → [..., 4]."""
    q = np.asarray(q, dtype=float)
    return np.where(q[..., :1] < 0, -q, q)


def conj(q: np.ndarray) -> np.ndarray:
    """Conjugate = inverse of a unit quaternion: ``conj(q_a_from_b) = q_b_from_a``. [..., 4]."""
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


inv = conj


def mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p ⊗ q`` [..., 4] (broadcast); ``mul(q_a_from_b, q_b_from_c) = q_a_from_c``."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    pw, px, py, pz = np.moveaxis(p, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def rotate(q_a_from_b: np.ndarray, v_b: np.ndarray) -> np.ndarray:
    """Rotate vectors: ``v_a = q ⊗ [0, v_b] ⊗ q*``. q [..., 4], v [..., 3] (broadcast) → [..., 3]."""
    q = np.asarray(q_a_from_b, dtype=float)
    v = np.asarray(v_b, dtype=float)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def to_matrix(q_a_from_b: np.ndarray) -> np.ndarray:
    """Rotation matrix ``R_a_from_b`` [..., 3, 3] of unit quaternions [..., 4]."""
    q = np.asarray(q_a_from_b, dtype=float)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def from_matrix(R_a_from_b: np.ndarray) -> np.ndarray:
    """Unit quaternion [..., 4] (w ≥ 0) of rotation matrices [..., 3, 3].

    Uses the numerically stable branch (largest of w, x, y, z) per element, so 180°
    rotations are exact.
    """
    R = np.asarray(R_a_from_b, dtype=float)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    # Four candidate 4·component² values; pick the largest per element.
    cand = np.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], -1)
    k = np.argmax(cand, axis=-1)
    s = np.sqrt(np.maximum(np.take_along_axis(cand, k[..., None], -1)[..., 0], _EPS)) * 2.0  # 4·|c|
    r21_m_r12 = R[..., 2, 1] - R[..., 1, 2]
    r02_m_r20 = R[..., 0, 2] - R[..., 2, 0]
    r10_m_r01 = R[..., 1, 0] - R[..., 0, 1]
    r01_p_r10 = R[..., 0, 1] + R[..., 1, 0]
    r02_p_r20 = R[..., 0, 2] + R[..., 2, 0]
    r12_p_r21 = R[..., 1, 2] + R[..., 2, 1]
    options = np.stack(
        [
            np.stack([0.25 * s, r21_m_r12 / s, r02_m_r20 / s, r10_m_r01 / s], -1),
            np.stack([r21_m_r12 / s, 0.25 * s, r01_p_r10 / s, r02_p_r20 / s], -1),
            np.stack([r02_m_r20 / s, r01_p_r10 / s, 0.25 * s, r12_p_r21 / s], -1),
            np.stack([r10_m_r01 / s, r02_p_r20 / s, r12_p_r21 / s, 0.25 * s], -1),
        ],
        axis=-2,
    )
    q = np.take_along_axis(options, k[..., None, None], -2)[..., 0, :]
    return canonical(normalize(q))


def from_rotvec(rotvec: np.ndarray) -> np.ndarray:
    """Exponential map: rotation vector (axis·angle, rad) [..., 3] → unit quaternion [..., 4]."""
    v = np.asarray(rotvec, dtype=float)
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(half)/angle with a Taylor expansion near zero.
    small = angle < 1e-6
    k = np.where(small, 0.5 - angle**2 / 48.0, np.sin(half) / np.where(small, 1.0, angle))
    return np.concatenate([np.cos(half), k * v], axis=-1)


def as_rotvec(q: np.ndarray) -> np.ndarray:
    """Logarithm map: unit quaternion [..., 4] → rotation vector [..., 3], angle in [0, π]."""
    q = canonical(normalize(q))
    w = np.clip(q[..., :1], -1.0, 1.0)
    u = q[..., 1:]
    s = np.linalg.norm(u, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, w)
    small = s < 1e-9
    k = np.where(small, 2.0 / np.maximum(w, _EPS), angle / np.where(small, 1.0, s))
    return k * u


def angle(q: np.ndarray) -> np.ndarray:
    """Rotation angle of unit quaternions [..., 4] in rad, in [0, π]. Returns [...]."""
    q = np.asarray(q, dtype=float)
    s = np.linalg.norm(q[..., 1:], axis=-1)
    return 2.0 * np.arctan2(s, np.abs(q[..., 0]))


def angle_between(q_a: np.ndarray, q_b: np.ndarray) -> np.ndarray:
    """Geodesic distance between rotations [..., 4] in rad, in [0, π] (q and -q are equal)."""
    return angle(mul(conj(q_b), q_a))


def slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation along the short arc.

    q0, q1: [..., 4] unit quaternions; t: [...] fraction in [0, 1] (broadcast). Returns [..., 4].
    """
    q0 = np.asarray(q0, dtype=float)
    q1 = np.asarray(q1, dtype=float)
    t = np.asarray(t, dtype=float)[..., None]
    d = mul(conj(q0), q1)
    d = canonical(d)
    return normalize(mul(q0, from_rotvec(t * as_rotvec(d))))


def from_two_vectors(v_from: np.ndarray, v_to: np.ndarray) -> np.ndarray:
    """Shortest-arc rotation q with ``rotate(q, v_from) ∥ v_to``. [..., 3] → [..., 4].

    Antiparallel inputs give a 180° rotation about an axis perpendicular to ``v_from``.
    """
    a = np.asarray(v_from, dtype=float)
    b = np.asarray(v_to, dtype=float)
    a = a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), _EPS)
    b = b / np.maximum(np.linalg.norm(b, axis=-1, keepdims=True), _EPS)
    a, b = np.broadcast_arrays(a, b)
    d = np.sum(a * b, axis=-1, keepdims=True)
    c = np.cross(a, b)
    q = np.concatenate([1.0 + d, c], axis=-1)
    # Antiparallel: pick any axis perpendicular to a.
    anti = (1.0 + d[..., 0]) < 1e-9
    if np.any(anti):
        helper = np.where(np.abs(a[..., :1]) < 0.9, np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))
        axis = np.cross(a, helper)
        q = np.where(anti[..., None], np.concatenate([np.zeros_like(d), axis], -1), q)
    return normalize(q)


def integrate_rate(q: np.ndarray, omega_body: np.ndarray, dt: np.ndarray | float) -> np.ndarray:
    """One exact step of ``q̇ = ½ q ⊗ [0, ω]`` for constant body rate over ``dt``.

    q: [..., 4] q_world_from_body; omega_body: [..., 3] rad/s in the body frame; dt: s.
    Returns [..., 4], normalized.
    """
    dt = np.asarray(dt, dtype=float)
    return normalize(mul(q, from_rotvec(np.asarray(omega_body, dtype=float) * dt[..., None])))


def relative_rate(q0: np.ndarray, q1: np.ndarray, dt: np.ndarray | float) -> np.ndarray:
    """Constant body-frame angular rate that turns q0 into q1 over dt. [..., 4] → [..., 3] rad/s."""
    return as_rotvec(mul(conj(q0), q1)) / np.asarray(dt, dtype=float)[..., None]
