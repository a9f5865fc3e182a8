"""Orientation representations for learning: the thesis' 6-parameter and 3-parameter forms, and Zhou's 6D.

All functions take and return arrays with leading batch dimensions ``[...]``. Matrix elements are
named as in the thesis, 1-based: ``r_ij`` is row i, column j of ``R_a_from_b`` (``R[..., i-1, j-1]``),
so column 1 is frame b's x axis in frame a and row 3 is frame a's z axis in frame b.

**6-parameter (thesis eq. 7.3, Appendix A)**: ``[r11, r21, r31, r32, r33, r22]`` — the first column,
the rest of the last row, and r22. With a vertical z axis in frame a (ENU world, ZYX yaw–pitch–roll of
eq. 7.3), yaw γ = atan2(r21, r11), pitch θ = atan2(−r31, √(r32² + r33²)), roll φ = atan2(r32, r33).

**3-parameter (magnetometer-free)**: ``[r31, r32, r33]``, the last row: frame a's z axis (up, when a is
ENU) seen in frame b, i.e. gravity's direction in the sensor frame. It does not change when R is
turned about a's z axis (R → R_z(ψ)·R), so it carries pitch and roll but no yaw (heading).

**Zhou 6D** (Zhou et al., CVPR 2019, "On the continuity of rotation representations in neural
networks"): the first two columns ``[r11, r21, r31, r12, r22, r32]``; back to a rotation by
Gram–Schmidt, which accepts any input whose two 3-vectors are not parallel (network outputs).

Where we differ from the thesis (also in docs/conventions.md):

* Eq. (A.1d) as printed, ``c31·c23 − c21·r22 = c32``, is not an identity of rotation matrices. The
  cofactor identities (each element of a rotation matrix equals its cofactor) that the appendix
  means are r13 = r21 r32 − r22 r31 (A.1a, correct), r23 = r12 r31 − r11 r32 (A.1b, correct),
  r33 = r11 r22 − r12 r21 (A.1c, correct) and r12 = r23 r31 − r21 r33 (what A.1d should read).
* The indeterminate case is |r31| = 1 (pitch ±90°): the thesis names only [0, 0, 1, 0, 0], but
  [0, 0, −1, 0, 0] is indeterminate too. There the 5 parameters fix only pitch, and r22 fixes the
  remaining angle α of the 2×2 block only up to α ↔ π − α (r22 = sin α gives cos α = ±√(1 − r22²)):
  no single extra element removes the ambiguity. :func:`from_6param` then picks the solution with
  r12 ≥ 0 (documented convention). Everywhere else the six parameters give R uniquely.
* Eq. (7.3) writes tan⁻¹(r21/r11) and tan⁻¹(r32/r33); those lose the quadrant. We use atan2
  (:func:`ypr_from_6param`).
"""

from __future__ import annotations

import numpy as np

from imocap.core import rotations as rot

#: Indices into the 6-parameter vector [r11, r21, r31, r32, r33, r22] that the 3-parameter form keeps.
THREE_PARAM_INDEX: tuple[int, int, int] = (2, 3, 4)

#: Below this √(1 − r31²) the 6-parameter reconstruction treats the pose as the indeterminate case.
INDETERMINATE_TOL = 1e-9


def _as_matrix(R_or_q: np.ndarray) -> np.ndarray:
    """Accept rotation matrices [..., 3, 3] or unit quaternions [..., 4]; return matrices."""
    x = np.asarray(R_or_q, dtype=float)
    if x.shape[-2:] == (3, 3):
        return x
    if x.shape[-1:] == (4,):
        return rot.to_matrix(rot.normalize(x))
    raise ValueError(f"expected rotation matrices [..., 3, 3] or quaternions [..., 4], got shape {x.shape}")


# --- thesis 6-parameter ------------------------------------------------------------------------------


def to_6param(R_a_from_b: np.ndarray) -> np.ndarray:
    """Thesis 6-parameter form [..., 6] = [r11, r21, r31, r32, r33, r22].

    R_a_from_b: rotation matrices [..., 3, 3] or unit quaternions [..., 4].
    """
    R = _as_matrix(R_a_from_b)
    return np.stack(
        [R[..., 0, 0], R[..., 1, 0], R[..., 2, 0], R[..., 2, 1], R[..., 2, 2], R[..., 1, 1]],
        axis=-1,
    )


def _perpendicular_basis(c1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors u, v [..., 3] with (c1, u, v) right-handed orthonormal, for unit c1 [..., 3]."""
    helper = np.where(np.abs(c1[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    u = np.cross(c1, helper)
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    v = np.cross(c1, u)
    return u, v


def from_6param(p6: np.ndarray) -> np.ndarray:
    """Rotation matrices R [..., 3, 3] from the thesis 6-parameter form [..., 6] = [r11, r21, r31, r32, r33, r22].

    Columns 2 and 3 of R are c2 = cos α·u + sin α·v and c3 = c1 × c2 for an orthonormal basis (u, v)
    of the plane perpendicular to c1 = [r11, r21, r31]. The three known elements r22 (= c2·y),
    r32 (= c2·z) and r33 (= c3·z) are linear in (cos α, sin α); we solve them in the least-squares
    sense and normalise, so exact input is reproduced exactly and slightly noisy input (a network's
    output) still gives a rotation. In the indeterminate case |r31| = 1 only r22 informs α and two
    rotations fit; we return the one with r12 ≥ 0 (see the module docstring).
    """
    p6 = np.asarray(p6, dtype=float)
    if p6.shape[-1:] != (6,):
        raise ValueError(f"6-parameter input must have shape [..., 6], got {p6.shape}")
    c1 = p6[..., 0:3]
    c1 = c1 / np.maximum(np.linalg.norm(c1, axis=-1, keepdims=True), 1e-12)
    r32, r33, r22 = p6[..., 3], p6[..., 4], p6[..., 5]
    u, v = _perpendicular_basis(c1)
    # A [..., 3, 2] @ [cos α, sin α] = [r22, r32, r33]
    A = np.stack(
        [
            np.stack([u[..., 1], v[..., 1]], -1),
            np.stack([u[..., 2], v[..., 2]], -1),
            np.stack([v[..., 2], -u[..., 2]], -1),
        ],
        axis=-2,
    )
    y = np.stack([r22, r32, r33], -1)
    # Normal equations, solved by eigen-decomposition so the rank-1 (indeterminate) case is explicit.
    N = np.swapaxes(A, -1, -2) @ A  # [..., 2, 2]
    w, V = np.linalg.eigh(N)  # ascending eigenvalues
    Aty = (np.swapaxes(A, -1, -2) @ y[..., None])[..., 0]  # [..., 2]
    coef = np.einsum("...ij,...i->...j", V, Aty)  # components along eigenvectors
    strong = V[..., :, 1] * (coef[..., 1] / np.maximum(w[..., 1], 1e-300))[..., None]
    weak_ok = w[..., 0] > INDETERMINATE_TOL**2
    weak_ls = V[..., :, 0] * (coef[..., 0] / np.where(weak_ok, w[..., 0], 1.0))[..., None]
    # Indeterminate: the weak component's size follows from |(cos α, sin α)| = 1; its sign from r12 ≥ 0.
    mag = np.sqrt(np.maximum(0.0, 1.0 - np.sum(strong**2, axis=-1)))
    n = V[..., :, 0]
    c2_plus = (strong[..., :1] + mag[..., None] * n[..., :1]) * u + (strong[..., 1:] + mag[..., None] * n[..., 1:]) * v
    sign = np.where(c2_plus[..., 0] >= 0.0, 1.0, -1.0)
    weak_fix = n * (sign * mag)[..., None]
    cs = strong + np.where(weak_ok[..., None], weak_ls, weak_fix)
    cs = cs / np.maximum(np.linalg.norm(cs, axis=-1, keepdims=True), 1e-12)
    c2 = cs[..., :1] * u + cs[..., 1:] * v
    c3 = np.cross(c1, c2)
    return np.stack([c1, c2, c3], axis=-1)


def ypr_from_6param(p6: np.ndarray) -> np.ndarray:
    """Yaw, pitch, roll [..., 3] rad (ZYX, eq. 7.3 with atan2) from the 6-parameter form [..., 6].

    γ = atan2(r21, r11), θ = atan2(−r31, √(r32² + r33²)), φ = atan2(r32, r33). At pitch ±90° yaw and
    roll are not separately defined by eq. 7.3; this returns what atan2 gives there (use
    ``rotations.as_euler(..., 'ZYX')`` of :func:`from_6param` for the gimbal-lock convention).
    """
    p6 = np.asarray(p6, dtype=float)
    r11, r21, r31, r32, r33 = (p6[..., i] for i in range(5))
    return np.stack([np.arctan2(r21, r11), np.arctan2(-r31, np.hypot(r32, r33)), np.arctan2(r32, r33)], -1)


# --- magnetometer-free 3-parameter ------------------------------------------------------------------


def to_3param(R_a_from_b: np.ndarray) -> np.ndarray:
    """Yaw-free 3-parameter form [..., 3] = [r31, r32, r33] (last row); input as :func:`to_6param`.

    Equals the 6-parameter form with r11, r21, r22 dropped (``p6[..., THREE_PARAM_INDEX]``). Unit
    norm; invariant under R → R_z(ψ)·R (heading), so magnetic disturbance of yaw does not reach it.
    """
    R = _as_matrix(R_a_from_b)
    return R[..., 2, :].copy()


def from_3param(p3: np.ndarray, yaw: np.ndarray | float = 0.0) -> np.ndarray:
    """Rotation matrices [..., 3, 3] with last row p3 [..., 3] and the given ZYX yaw (rad, default 0).

    The 3-parameter form does not determine yaw; this inverse returns R = R_z(yaw)·R_y(θ)·R_x(φ) with
    pitch θ and roll φ from p3 (normalised first): θ = atan2(−r31, √(r32² + r33²)), φ = atan2(r32, r33).
    At |r31| = 1 roll is not defined and is set to 0.
    """
    p3 = np.asarray(p3, dtype=float)
    if p3.shape[-1:] != (3,):
        raise ValueError(f"3-parameter input must have shape [..., 3], got {p3.shape}")
    p3 = p3 / np.maximum(np.linalg.norm(p3, axis=-1, keepdims=True), 1e-12)
    pitch = np.arctan2(-p3[..., 0], np.hypot(p3[..., 1], p3[..., 2]))
    roll = np.where(np.hypot(p3[..., 1], p3[..., 2]) < 1e-12, 0.0, np.arctan2(p3[..., 1], p3[..., 2]))
    yaw = np.broadcast_to(np.asarray(yaw, dtype=float), pitch.shape)
    return rot.to_matrix(rot.from_euler(np.stack([yaw, pitch, roll], -1), "ZYX"))


# --- Zhou et al. 6D ---------------------------------------------------------------------------------


def to_6d(R_a_from_b: np.ndarray) -> np.ndarray:
    """Zhou 6D form [..., 6] = [r11, r21, r31, r12, r22, r32] (first two columns) of matrices or quaternions."""
    R = _as_matrix(R_a_from_b)
    return np.concatenate([R[..., :, 0], R[..., :, 1]], axis=-1)


def from_6d(d6: np.ndarray) -> np.ndarray:
    """Rotation matrices [..., 3, 3] from 6D vectors [..., 6] by Gram–Schmidt.

    b1 = a1/|a1|, b2 = (a2 − (b1·a2) b1)/|…|, b3 = b1 × b2; exact for exact input, a valid rotation
    for any input whose halves are not parallel (ValueError when they are, or are zero).
    """
    d6 = np.asarray(d6, dtype=float)
    if d6.shape[-1:] != (6,):
        raise ValueError(f"6D input must have shape [..., 6], got {d6.shape}")
    a1, a2 = d6[..., 0:3], d6[..., 3:6]
    n1 = np.linalg.norm(a1, axis=-1, keepdims=True)
    b1 = a1 / np.maximum(n1, 1e-300)
    a2p = a2 - np.sum(b1 * a2, axis=-1, keepdims=True) * b1
    n2 = np.linalg.norm(a2p, axis=-1, keepdims=True)
    if np.any(n1 < 1e-12) or np.any(n2 < 1e-12):
        raise ValueError("6D input has a zero first half or parallel halves; no rotation is defined for it")
    b2 = a2p / n2
    b3 = np.cross(b1, b2)
    return np.stack([b1, b2, b3], axis=-1)
