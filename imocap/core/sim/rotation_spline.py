"""A C²-smooth rotation curve through keyframes, with analytic angular rate and acceleration.

Why not plain slerp: slerp between frames has a piecewise-constant angular rate, so a gyroscope
would show steps at every motion frame and an accelerometer away from the rotation centre would
see impulses (the tangential acceleration of a rate step). The sensors need a rotation curve
whose rate and acceleration are continuous.

The curve is a cumulative cubic B-spline on unit quaternions (Kim, Kim & Shin 1995): on knot
interval i (t = (i + u)·h, u ∈ [0, 1))::

    q(t) = c_i ⊗ exp(λ1(u)·Ω_i) ⊗ exp(λ2(u)·Ω_{i+1}) ⊗ exp(λ3(u)·Ω_{i+2}),
    Ω_j = log(c_j* ⊗ c_{j+1})        (a rotation vector, rad),
    λ1 = (5 + 3u − 3u² + u³)/6,  λ2 = (1 + 3u + 3u² − 2u³)/6,  λ3 = u³/6.

It is C² and uses only small relative rotations Ω (no singularity at 180°, any number of turns).
A B-spline does not pass through its control points, so the control points ``c`` are solved for
(a tangent-space Newton iteration with the tridiagonal (1, 4, 1)/6 system) such that the curve
passes through every keyframe to 1e-10 rad. At the ends the control polygon is extended at
constant rate, which makes the end keyframes exact and the curve continue at constant rate past
the last keyframe (used for the last frame interval, up to one frame beyond the last keyframe).

Derivatives are analytic (Sommer et al. 2020, "Efficient derivative computation for cumulative
B-splines on Lie groups"): with A_j = exp(λ_j Ω_j), ν_j = λ̇_j Ω_j::

    ω_0 = α_0 = 0,
    ω_j = A_j* ω_{j−1} A_j + ν_j,
    α_j = A_j* α_{j−1} A_j + (A_j* ω_{j−1} A_j) × ν_j + λ̈_j Ω_j,

giving the body-frame angular rate ω = ω_3 (rad/s) and its body-frame derivative α = α_3
(rad/s², equal to the world angular acceleration rotated into the body frame).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_banded

from imocap.core import rotations as rot


def _basis(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cumulative basis λ [..., 3], dλ/du and d²λ/du² of the uniform cubic B-spline at u [...]."""
    u2 = u * u
    u3 = u2 * u
    lam = np.stack([(5 + 3 * u - 3 * u2 + u3) / 6, (1 + 3 * u + 3 * u2 - 2 * u3) / 6, u3 / 6], -1)
    dlam = np.stack([(3 - 6 * u + 3 * u2) / 6, (3 + 6 * u - 6 * u2) / 6, 3 * u2 / 6], -1)
    ddlam = np.stack([(-6 + 6 * u) / 6, (6 - 12 * u) / 6, u], -1)
    return lam, dlam, ddlam


def _extend_ends(c: np.ndarray) -> np.ndarray:
    """Set c[0], c[-2], c[-1] from their neighbours so the control polygon turns at constant rate there.

    c: [M + 3, ..., 4] with c[1..M] holding the interior control points. Modified in place and returned.
    """
    c[0] = rot.mul(c[1], rot.from_rotvec(-rot.as_rotvec(rot.mul(rot.conj(c[1]), c[2]))))
    step = rot.from_rotvec(rot.as_rotvec(rot.mul(rot.conj(c[-4]), c[-3])))
    c[-2] = rot.normalize(rot.mul(c[-3], step))
    c[-1] = rot.normalize(rot.mul(c[-2], step))
    return c


def _omegas(c: np.ndarray) -> np.ndarray:
    """Ω_j = log(c_j* c_{j+1}) [M + 2, ..., 3] rad of control points c [M + 3, ..., 4]."""
    return rot.as_rotvec(rot.mul(rot.conj(c[:-1]), c[1:]))


def _at_knots(c: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Curve value at every keyframe time (u = 0 of intervals 0..M−1). Returns [M, ..., 4]."""
    m = c.shape[0] - 3
    q = rot.mul(c[:m], rot.from_rotvec(omega[:m] * (5.0 / 6.0)))
    return rot.mul(q, rot.from_rotvec(omega[1 : m + 1] * (1.0 / 6.0)))


@dataclass(frozen=True)
class RotationSpline:
    """Interpolating C² rotation curve on a uniform time grid.

    control: [M + 3, ..., 4] control quaternions; omega: [M + 2, ..., 3] rad, Ω between them;
    dt_s: knot spacing (s); t0_s: time of the first keyframe (s); n_keys: M keyframes.
    Evaluate within [t0_s, t0_s + M·dt_s] (the last interval continues at constant rate).
    """

    control: np.ndarray
    omega: np.ndarray
    dt_s: float
    t0_s: float
    n_keys: int

    @classmethod
    def fit(
        cls, q_keys: np.ndarray, dt_s: float, t0_s: float = 0.0, tol_rad: float = 1e-10, max_iter: int = 20
    ) -> RotationSpline:
        """Solve control points so the curve passes through keyframes q_keys [M, ..., 4] spaced dt_s apart.

        Consecutive keyframes must differ by less than 180° (any real motion sampled at ≥ 10 Hz does).
        """
        x = rot.normalize(np.asarray(q_keys, dtype=float))
        m = x.shape[0]
        if m < 2:
            raise ValueError(f"rotation spline: need at least 2 keyframes, got {m}")
        # Make neighbours share a hemisphere so that the iteration starts close.
        c = np.empty((m + 3, *x.shape[1:]))
        c[1 : m + 1] = x
        _extend_ends(c)
        batch = x.shape[1:-1]
        # Banded (1, 4, 1)/6 system for the interior control points; the two end rows are identity.
        ab = np.zeros((3, m))
        ab[0, 2:] = 1.0 / 6.0
        ab[1, :] = 4.0 / 6.0
        ab[2, :-2] = 1.0 / 6.0
        ab[1, 0] = ab[1, -1] = 1.0
        if m > 1:
            ab[0, 1] = 0.0
            ab[2, -2] = 0.0
        for _ in range(max_iter):
            omega = _omegas(c)
            err = rot.as_rotvec(rot.mul(rot.conj(_at_knots(c, omega)), x))  # [M, ..., 3] rad
            if float(np.max(np.abs(err))) < tol_rad:
                break
            delta = solve_banded((1, 1), ab, err.reshape(m, -1)).reshape(m, *batch, 3)
            c[1 : m + 1] = rot.normalize(rot.mul(c[1 : m + 1], rot.from_rotvec(delta)))
            _extend_ends(c)
        else:
            raise RuntimeError(
                f"rotation spline: keyframes not matched to {tol_rad} rad after {max_iter} iterations "
                f"(max error {np.max(np.abs(err)):.3g} rad); are consecutive frames less than 180° apart?"
            )
        return cls(control=c, omega=_omegas(c), dt_s=float(dt_s), t0_s=float(t0_s), n_keys=m)

    @property
    def t_end_s(self) -> float:
        """Last time the curve may be evaluated at: one interval past the last keyframe (s)."""
        return self.t0_s + self.n_keys * self.dt_s

    def _locate(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = (np.asarray(t_s, dtype=float) - self.t0_s) / self.dt_s
        i = np.clip(np.floor(s).astype(np.int64), 0, self.n_keys - 1)
        return i, s - i

    def orientation(self, t_s: np.ndarray) -> np.ndarray:
        """q(t) [N, ..., 4] at times t_s [N] (s)."""
        i, u = self._locate(t_s)
        lam, _, _ = _basis(u)
        bshape = (len(i),) + (1,) * (self.control.ndim - 1)
        q = self.control[i]
        for j in range(3):
            q = rot.mul(q, rot.from_rotvec(lam[:, j].reshape(bshape) * self.omega[i + j]))
        return rot.normalize(q)

    def evaluate(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Orientation, body rate and body angular acceleration at times t_s [N] (s).

        Returns (q [N, ..., 4], omega_body [N, ..., 3] rad/s, alpha_body [N, ..., 3] rad/s²), where
        the batch dimensions ``...`` are those of the keyframes.
        """
        i, u = self._locate(t_s)
        lam, dlam, ddlam = _basis(u)
        h = self.dt_s
        bshape = (len(i),) + (1,) * (self.control.ndim - 2)
        q = self.control[i]
        w = np.zeros((*q.shape[:-1], 3))
        a = np.zeros_like(w)
        for j in range(3):
            om = self.omega[i + j]
            A = rot.from_rotvec(lam[:, j].reshape(*bshape, 1) * om)
            Ac = rot.conj(A)
            nu = (dlam[:, j] / h).reshape(*bshape, 1) * om
            w_rot = rot.rotate(Ac, w)
            a = rot.rotate(Ac, a) + rot.cross(w_rot, nu) + (ddlam[:, j] / (h * h)).reshape(*bshape, 1) * om
            w = w_rot + nu
            q = rot.mul(q, A)
        return rot.normalize(q), w, a
