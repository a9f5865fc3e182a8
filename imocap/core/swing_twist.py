"""Swing–twist decomposition and the (s1, s2, τ) joint parameterisation of thesis §6.4.1.

A joint rotation q (``q_parent_from_child``, [..., 4]) is split into a twist about a coordinate
axis (the child limb's axis: y for SMPL legs and spine, x for SMPL arms) and a swing whose axis is
perpendicular to it. The thesis composes them as

    q = q_twist ⊗ q_swing,   q_twist = (c_y, 0, s_y, 0),   q_swing = (c_zx, s_x, 0, s_z)   (twist axis y)

and parameterises the swing by its exponential map η_swing = (s1, 0, s2) and the twist by its angle
τ (η_twist = (0, τ, 0)). In words: q first swings about an axis in the child's x–z plane, then
twists about y. The twist quaternion is the normalised projection (q_w, 0, q_y, 0); the thesis'
closed forms (c_y, s_y, c_zx, s_x, s_z) follow from ``q_swing = q_twist* ⊗ q``.

``order='swing_twist'`` gives the other common decomposition, q = q_swing ⊗ q_twist (twist first,
about the child's own axis; then the swing carries that axis to where q carries it), which has the
same twist angle and a different swing; use it when the swing should describe where the limb points.

Conventions and where we differ from the thesis (also in docs/conventions.md):

* The thesis' closed forms are quadratic in q except c_y, s_y, whose ratio is sign-free, so they
  already give the same (s1, s2, τ) for q and −q; we canonicalise q (w ≥ 0) anyway so that the
  returned q_swing and q_twist quaternions compose back to q itself, not only to ±q.
* τ = 2·atan2(s_y, c_y) ∈ [−π, π] (the thesis writes arctan(s_y/c_y): equal for c_y ≠ 0 but it
  divides by zero at a 180° twist, c_y = 0, and its range (−π, π) misses that case).
* Swing magnitude |(s1, s2)| ∈ [0, π].
* Singular case q_w² + q_axis² = 0 (a 180° rotation about an axis perpendicular to the twist axis):
  the twist is not defined; we return τ = 0 and put the whole rotation in the swing.
* Components: for twist axis y, (s1, s2) = swing exp-map (x, z) as the thesis; for x, (y, z); for z,
  (x, y) — the two other axes in increasing order.
"""

from __future__ import annotations

import numpy as np

from imocap.core import rotations as rot

_AXES = {"x": 0, "y": 1, "z": 2}

#: Below this √(q_w² + q_axis²) the twist is undefined (swing of 180°); τ is set to 0.
TWIST_SINGULAR_TOL = 1e-12


def _axis_index(axis: str) -> int:
    if axis not in _AXES:
        raise ValueError(f"twist axis {axis!r} is not valid: use 'x', 'y' or 'z' (SMPL legs/spine: 'y', arms: 'x')")
    return _AXES[axis]


def _check_order(order: str) -> None:
    if order not in ("twist_swing", "swing_twist"):
        raise ValueError(f"order {order!r} is not valid: use 'twist_swing' (thesis §6.4.1) or 'swing_twist'")


def _swing_axes(k: int) -> tuple[int, int]:
    return tuple(i for i in range(3) if i != k)  # type: ignore[return-value]


def decompose(q: np.ndarray, axis: str = "y", order: str = "twist_swing") -> tuple[np.ndarray, np.ndarray]:
    """Split unit quaternions q [..., 4] into (q_swing [..., 4], q_twist [..., 4]), both with w ≥ 0.

    order 'twist_swing' (thesis): q = ±q_twist ⊗ q_swing; 'swing_twist': q = ±q_swing ⊗ q_twist.
    q_twist is a rotation about ``axis``; q_swing's rotation axis is perpendicular to ``axis``.
    """
    k = _axis_index(axis)
    _check_order(order)
    q = rot.canonical(rot.normalize(q))
    n = np.hypot(q[..., 0], q[..., 1 + k])
    singular = n < TWIST_SINGULAR_TOL
    twist = np.zeros_like(q)
    twist[..., 0] = np.where(singular, 1.0, q[..., 0] / np.where(singular, 1.0, n))
    twist[..., 1 + k] = np.where(singular, 0.0, q[..., 1 + k] / np.where(singular, 1.0, n))
    if order == "twist_swing":
        swing = rot.mul(rot.conj(twist), q)
    else:
        swing = rot.mul(q, rot.conj(twist))
    swing[..., 1 + k] = 0.0  # exactly zero by construction; remove round-off
    return rot.canonical(rot.normalize(swing)), twist


def to_swing_twist(q: np.ndarray, axis: str = "y", order: str = "twist_swing") -> np.ndarray:
    """(s1, s2, τ) [..., 3] rad of unit quaternions q [..., 4] (q and −q give the same values).

    (s1, s2): the swing's exponential map on the two axes other than ``axis`` (|swing| ≤ π);
    τ: twist angle about ``axis`` in [−π, π]. See the module docstring for the convention.
    """
    k = _axis_index(axis)
    swing, twist = decompose(q, axis, order)
    eta = rot.as_rotvec(swing)
    i, j = _swing_axes(k)
    tau = 2.0 * np.arctan2(twist[..., 1 + k], twist[..., 0])
    return np.stack([eta[..., i], eta[..., j], tau], axis=-1)


def from_swing_twist(params: np.ndarray, axis: str = "y", order: str = "twist_swing") -> np.ndarray:
    """Unit quaternions [..., 4] (w ≥ 0) from (s1, s2, τ) [..., 3] rad; inverse of :func:`to_swing_twist`.

    q = exp(τ·axis) ⊗ exp(s1·e_i + s2·e_j) for 'twist_swing', the product reversed for 'swing_twist'.
    Exact round trip for |swing| < π and |τ| < π (at exactly π the rotation is reproduced, the
    parameters may come back with the other sign).
    """
    k = _axis_index(axis)
    _check_order(order)
    params = np.asarray(params, dtype=float)
    if params.shape[-1:] != (3,):
        raise ValueError(f"swing–twist parameters must have shape [..., 3] (s1, s2, τ), got {params.shape}")
    i, j = _swing_axes(k)
    eta_swing = np.zeros(params.shape)
    eta_swing[..., i] = params[..., 0]
    eta_swing[..., j] = params[..., 1]
    eta_twist = np.zeros(params.shape)
    eta_twist[..., k] = params[..., 2]
    swing, twist = rot.from_rotvec(eta_swing), rot.from_rotvec(eta_twist)
    q = rot.mul(twist, swing) if order == "twist_swing" else rot.mul(swing, twist)
    return rot.canonical(q)


def thesis_closed_form(q: np.ndarray) -> np.ndarray:
    """(s1, s2, τ) [..., 3] by the literal formulas of §6.4.1 (twist axis y), for q [..., 4] with q_w ≥ 0.

    Reference implementation of the printed equations, kept to test :func:`to_swing_twist` against
    (requires q_w ≠ 0 and q_w² + q_y² > 0: it divides by c_y and by n).
    """
    q = np.asarray(q, dtype=float)
    qs, qx, qy, qz = (q[..., i] for i in range(4))
    n = np.sqrt(qs**2 + qy**2)
    c_y, s_y = qs / n, qy / n
    c_zx = (qs**2 + qy**2) / n
    s_x = (qs * qx - qy * qz) / n
    s_z = (qs * qz + qx * qy) / n
    tau = 2.0 * np.arctan(s_y / c_y)
    m = np.sqrt(s_x**2 + s_z**2)
    g = np.where(m > 1e-15, 2.0 * np.arctan(m / c_zx) / np.where(m > 1e-15, m, 1.0), 2.0 / c_zx)
    return np.stack([g * s_x, g * s_z, tau], axis=-1)
