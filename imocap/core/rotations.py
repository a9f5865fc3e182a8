"""Rotations: quaternions, matrices and exponential maps, vectorised over leading dimensions.

Convention (docs/conventions.md): quaternions are ``[w, x, y, z]``, Hamilton product, unit
norm. ``q_a_from_b`` maps a vector expressed in frame b into frame a:
``v_a = rotate(q_a_from_b, v_b)``, and ``q_a_from_c = mul(q_a_from_b, q_b_from_c)``.
Rotation matrices follow the same reading: ``v_a = R_a_from_b @ v_b``. Exponential maps
(rotation vectors) are axis × angle in radians.

Every function accepts arrays with any number of leading batch dimensions ``[...]`` and
broadcasts them where two inputs are combined.

Euler angles (:func:`from_euler`, :func:`as_euler`) are intrinsic, named by upper-case orders
('XYZ', 'ZYX', 'YXY', ...), as scipy's upper-case orders. Learning representations live beside
this module: :mod:`imocap.core.representations` (thesis 6-parameter and 3-parameter forms, Zhou's
6D) and :mod:`imocap.core.swing_twist` (the (s1, s2, τ) swing–twist parameterisation of §6.4.1).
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
    # Sign of the first non-zero component, so 180° rotations (w = 0) get one canonical form too.
    nonzero = q != 0
    first = np.take_along_axis(q, np.argmax(nonzero, axis=-1)[..., None], -1)
    return np.where(first < 0, -q, q)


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


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b for [..., 3] arrays (broadcast) → [..., 3]; written out, ~3× faster than np.cross on small rows."""
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx], axis=-1)


def rotate(q_a_from_b: np.ndarray, v_b: np.ndarray) -> np.ndarray:
    """Rotate vectors: ``v_a = q ⊗ [0, v_b] ⊗ q*``. q [..., 4], v [..., 3] (broadcast) → [..., 3]."""
    q = np.asarray(q_a_from_b, dtype=float)
    v = np.asarray(v_b, dtype=float)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * cross(u, v)
    return v + w * t + cross(u, t)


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

    Within ~0.1° of antiparallel the shortest arc is ill-conditioned (``1 + a·b`` cancels); there the
    rotation goes through a vector perpendicular to ``v_from`` (two well-conditioned 90° arcs), which
    still maps ``v_from`` exactly onto ``v_to`` and is within 0.1° of the shortest arc.
    """
    a = np.asarray(v_from, dtype=float)
    b = np.asarray(v_to, dtype=float)
    a = a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), _EPS)
    b = b / np.maximum(np.linalg.norm(b, axis=-1, keepdims=True), _EPS)
    a, b = np.broadcast_arrays(a, b)
    q = _shortest_arc_unit(a, b)
    anti = np.sum(a * b, axis=-1) < -1.0 + 1e-6
    if np.any(anti):
        helper = np.where(np.abs(a[..., :1]) < 0.9, np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))
        p = cross(a, helper)
        p = p / np.linalg.norm(p, axis=-1, keepdims=True)
        via = mul(_shortest_arc_unit(p, b), _shortest_arc_unit(a, p))
        q = np.where(anti[..., None], via, q)
    return q


def _shortest_arc_unit(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Shortest arc between unit vectors [..., 3] that are not antiparallel → [..., 4]."""
    return normalize(np.concatenate([1.0 + np.sum(a * b, axis=-1, keepdims=True), cross(a, b)], axis=-1))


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


# --- quaternion log / exp -------------------------------------------------------------------------


def log(q: np.ndarray) -> np.ndarray:
    """Quaternion logarithm of unit quaternions [..., 4]: the vector part [..., 3] of log(q).

    ``log(q) = ½ as_rotvec(q)`` (half-angle × axis, rad), on the short arc (q and −q give the same).
    """
    return 0.5 * as_rotvec(q)


def exp(v: np.ndarray) -> np.ndarray:
    """Quaternion exponential of pure quaternions [0, v], v [..., 3] (rad, half-angle × axis) → [..., 4].

    Inverse of :func:`log`: ``exp(v) = from_rotvec(2 v)``.
    """
    return from_rotvec(2.0 * np.asarray(v, dtype=float))


# --- Euler angles ---------------------------------------------------------------------------------

_AXES = {"X": 0, "Y": 1, "Z": 2}


def _parse_order(order: str) -> tuple[int, int, int, bool]:
    """(i, j, k, proper) of an intrinsic Euler order; k is the third axis (Tait–Bryan) or the unused one."""
    if not isinstance(order, str) or len(order) != 3 or any(c not in _AXES for c in order):
        hint = ""
        if isinstance(order, str) and len(order) == 3 and set(order) <= set("xyz"):
            hint = (
                f"; lower-case (extrinsic) orders are not accepted: extrinsic '{order}' equals intrinsic "
                f"'{order[::-1].upper()}' with the angles reversed"
            )
        raise ValueError(
            f"Euler order {order!r} is not valid: use three upper-case axes such as 'XYZ', 'ZYX' or 'YXY' "
            f"(intrinsic, consecutive axes differ){hint}"
        )
    i, j, k = (_AXES[c] for c in order)
    if i == j or j == k:
        raise ValueError(f"Euler order {order!r}: consecutive axes must differ (e.g. 'XYZ', 'YXY')")
    proper = i == k
    if proper:
        k = 3 - i - j
    return i, j, k, proper


def _axis_quat(axis: int, a: np.ndarray) -> np.ndarray:
    """Quaternions [..., 4] of rotations by angles a [...] (rad) about coordinate axis 0/1/2."""
    a = np.asarray(a, dtype=float)
    q = np.zeros((*a.shape, 4))
    q[..., 0] = np.cos(0.5 * a)
    q[..., 1 + axis] = np.sin(0.5 * a)
    return q


def from_euler(angles: np.ndarray, order: str) -> np.ndarray:
    """Quaternion [..., 4] of intrinsic Euler angles [..., 3] (rad) in the named order.

    Intrinsic (rotating axes), as scipy's upper-case orders: ``order='XYZ'`` with angles
    (a, b, c) is a rotation by a about X, then by b about the once-rotated Y, then by c about the
    twice-rotated Z, i.e. ``R = R_X(a) · R_Y(b) · R_Z(c)`` and ``q = q_X(a) ⊗ q_Y(b) ⊗ q_Z(c)``.
    Any of the 6 Tait–Bryan orders (three different axes: 'XYZ', 'ZXY', 'ZYX', ...) and the 6
    proper Euler orders (first axis repeated: 'YXY' of the ISB shoulder, 'ZYZ', ...) is accepted.
    For a joint, ``q_parent_from_child = from_euler(angles, order)``: the first angle turns about
    the parent's axis, the last about the child's.
    """
    i, j, k, proper = _parse_order(order)
    angles = np.asarray(angles, dtype=float)
    if angles.shape[-1:] != (3,):
        raise ValueError(f"Euler angles must have shape [..., 3], got {angles.shape}")
    third = i if proper else k
    return mul(mul(_axis_quat(i, angles[..., 0]), _axis_quat(j, angles[..., 1])), _axis_quat(third, angles[..., 2]))


def _parity(i: int, j: int, k: int) -> float:
    """+1 when (i, j, k) is a cyclic permutation of (0, 1, 2), −1 otherwise."""
    return 1.0 if (j - i) % 3 == 1 and (k - j) % 3 == 1 else -1.0


#: Below this |cos b| (Tait–Bryan) or |sin b| (proper Euler), the first and third axes are treated
#: as aligned (gimbal lock): the first angle is set to 0 and the third takes the whole rotation.
GIMBAL_TOL = 1e-7


def as_euler(q: np.ndarray, order: str) -> np.ndarray:
    """Intrinsic Euler angles [..., 3] (rad) of unit quaternions [..., 4] in the named order.

    Inverse of :func:`from_euler` (see there for the convention). Ranges: first and third angle in
    (−π, π]; middle angle in [−π/2, π/2] for Tait–Bryan orders ('XYZ', 'ZYX', ...) and in [0, π]
    for proper Euler orders ('YXY', 'ZYZ', ...), which makes the decomposition unique away from
    gimbal lock. At gimbal lock (middle angle ±π/2 Tait–Bryan, 0 or π proper; tolerance
    ``GIMBAL_TOL``) only the sum or difference of first and third angle is defined: the first is set
    to 0 and the third absorbs the rotation, so ``from_euler(as_euler(q))`` is still ``q`` (±q).

    The third angle is computed from the residual rotation once the first two are known, so the
    reconstruction stays accurate near gimbal lock where the first angle is ill-conditioned.
    """
    i, j, k, proper = _parse_order(order)
    R = to_matrix(normalize(q))
    e = _parity(i, j, k)
    if proper:
        # R = R_i(a) R_j(b) R_i(c); k is the unused axis.
        sb = np.hypot(R[..., i, j], R[..., i, k])
        b = np.arctan2(sb, R[..., i, i])
        a = np.arctan2(R[..., j, i], -e * R[..., k, i])
        locked = sb < GIMBAL_TOL
        third = i
    else:
        # R = R_i(a) R_j(b) R_k(c).
        cb = np.hypot(R[..., i, i], R[..., i, j])
        b = np.arctan2(e * R[..., i, k], cb)
        a = np.arctan2(-e * R[..., j, k], R[..., k, k])
        locked = cb < GIMBAL_TOL
        third = k
    a = np.where(locked, 0.0, a)
    # Residual M = R_j(b)^T R_i(a)^T R must be a rotation about the third axis: read its angle.
    Ri = to_matrix(_axis_quat(i, a))
    Rj = to_matrix(_axis_quat(j, b))
    M = np.swapaxes(Rj, -1, -2) @ np.swapaxes(Ri, -1, -2) @ R
    l, m = (third + 1) % 3, (third + 2) % 3
    c = np.arctan2(M[..., m, l], M[..., l, l])
    return np.stack([a, b, c], axis=-1)
