"""Accelerometer (tilt) measurement update, thesis eq. 4.11 and 4.14–4.17.

Eq. 4.11 predicts gravity in the sensor frame, ``g_p = q⁻* ⊗ [0, 0, 1] ⊗ q⁻`` (ENU up), and the
residual is ``y_a = â − g_p``. We express the same residual in the world frame, where it is the
rotation that takes the measured up direction ``R⁻ â`` onto ``[0, 0, 1]``: a rotation of the
thesis' residual, so its norm (used by eq. 4.13) is unchanged, and its vertical component, which
carries no orientation information, drops out. The residual is the exact rotation vector, not the
small-angle difference, so a filter started far from the truth (identity) converges in a few
samples. After convergence the residual is taken *unnormalised* (:func:`tilt_residual_linear`,
see there for why). With the error state defined in the world frame (``q_true = exp(δθ) ⊗ q_est``) the
measurement Jacobian is ``H = [I₂ 0]``: the accelerometer observes the two tilt components and
nothing of heading.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from imocap.core import rotations as rot

H_ACC = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


@dataclass
class AccPrefilter:
    """Gyro-carried low-pass of the specific force in the sensor frame (our addition to eq. 4.11).

    Each sample, the previous average is turned into the current sensor frame by the step's
    rotation q_Δ (the same carry as eq. 4.19) and the new sample is blended in with
    ``1 − exp(−dt/acc_prefilter_tau)``. Gravity turns with the sensor and survives; body
    acceleration, whose integral is a bounded velocity change, averages out. The filter's own
    gain (a first-order low-pass of the tilt residual) and this one together attenuate body
    acceleration like a second-order low-pass — 1/250 at 2 Hz shaking instead of 1/40. Every
    sample enters with the same weight: down-weighting the large ones biases the average (the
    velocity change no longer cancels), which measured worse on BROAD.
    ``e_lp`` is the low-passed innovation magnitude, the evidence of eq. 4.13.
    """

    lp: np.ndarray = field(default_factory=lambda: np.zeros(3))  # m/s², sensor frame
    ok: bool = False
    e_lp: float = 0.0  # rad-equivalent

    def reset(self) -> None:
        self.ok = False

    def carry(self, q_delta: np.ndarray) -> None:
        """Turn the average into the current sensor frame (for a sample without a valid reading)."""
        if self.ok:
            self.lp = rot.rotate(rot.conj(q_delta), self.lp)

    def update(self, acc: np.ndarray, q_delta: np.ndarray, innovation: float, dt: float, tau: float) -> np.ndarray:
        """acc: [3] m/s² bias-corrected reading; q_delta: [4]; innovation: rad-equivalent of the raw
        sample; dt, tau: s. Returns the new average [3] m/s²."""
        if not self.ok:
            self.lp, self.ok = np.array(acc, dtype=float), True
        alpha = 1.0 - np.exp(-dt / tau) if tau > 0 else 1.0
        self.e_lp += alpha * (innovation - self.e_lp)
        pred = rot.rotate(rot.conj(q_delta), self.lp)
        self.lp = pred + alpha * (acc - pred)
        return self.lp


def predicted_gravity(q_world_from_sensor: np.ndarray) -> np.ndarray:
    """Eq. 4.11: unit up direction in the sensor frame. q: [..., 4] → [..., 3]."""
    return rot.rotate(rot.conj(q_world_from_sensor), np.array([0.0, 0.0, 1.0]))


def tilt_residual(q_pred: np.ndarray, acc_unit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tilt residual z [..., 2] (rad) and innovation angle [...] (rad) of a unit accelerometer reading.

    q_pred: [..., 4] predicted q_world_from_sensor; acc_unit: [..., 3] unit specific force in the
    sensor frame. z is the x/y part of the rotation vector that turns ``R⁻ â`` onto world up;
    for small errors z = (δθ_x, δθ_y), the tilt part of the error state.
    """
    a_w = rot.rotate(q_pred, acc_unit)
    axis = np.stack([a_w[..., 1], -a_w[..., 0]], axis=-1)  # a_w × e_z, its z component is 0
    s = np.linalg.norm(axis, axis=-1)
    angle = np.arctan2(s, a_w[..., 2])
    k = np.where(s > 1e-12, angle / np.maximum(s, 1e-12), 1.0)
    return axis * k[..., None], angle


def tilt_residual_linear(q_pred: np.ndarray, acc: np.ndarray, gravity: float) -> tuple[np.ndarray, np.ndarray]:
    """Linear tilt residual z [..., 2] (rad-equivalent) and its norm [...], for use after convergence.

    acc: [..., 3] m/s², specific force (not normalised); gravity: m/s². With a_w = R⁻ a the
    specific force in the world frame, z = (a_w,y, −a_w,x) / g ≈ (δθ_x, δθ_y) + a_body,⊥ / g.
    Unlike the unit-vector residual of eq. 4.11 this is *linear* in the body acceleration, so the
    filter's averaging of many samples (its gain is ~1/1000 per sample) averages body
    acceleration, which integrates to a bounded velocity change, out to zero. Normalising each
    sample first (â = a/|a|) makes that average biased when |a_body| is comparable to g: on a
    BROAD trial of fast shaking (|a| up to 97 m/s²) the normalised residual drove the tilt 27° off.
    """
    a_w = rot.rotate(q_pred, acc)
    z = np.stack([a_w[..., 1], -a_w[..., 0]], axis=-1) / gravity
    return z, np.linalg.norm(z, axis=-1)


def kalman_update(P: np.ndarray, z: np.ndarray, H: np.ndarray, r_var: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 4.14–4.17 for one measurement block: returns (δθ [3], P_post [3, 3]).

    P: [3, 3] prior error covariance (rad²); z: [m] residual; H: [m, 3]; r_var: [m] or scalar,
    measurement variance (diagonal R). S = H P Hᵀ + R, K = P Hᵀ S⁻¹, δθ = K z, P⁺ = (I − K H) P.
    P⁺ is symmetrised (round-off would otherwise make it drift from symmetric).
    """
    m = H.shape[0]
    S = H @ P @ H.T + np.diag(np.broadcast_to(np.asarray(r_var, dtype=float), (m,)))
    K = P @ H.T @ np.linalg.inv(S)
    dtheta = K @ z
    P_post = (np.eye(3) - K @ H) @ P
    return dtheta, 0.5 * (P_post + P_post.T)


def acc_update(P: np.ndarray, z: np.ndarray, r_var: float) -> tuple[np.ndarray, np.ndarray]:
    """Accelerometer correction (δθ_a [3], P_a [3, 3]) for tilt residual z [2] with variance r_var (rad²)."""
    return kalman_update(P, z, H_ACC, np.array([r_var, r_var]))
