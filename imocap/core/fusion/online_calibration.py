"""Online accelerometer and magnetometer bias, thesis eq. 4.18 (Gauss–Newton on the innovation loss).

The thesis minimises ``L(b) = ‖y(b)‖²_{S⁻¹} + log det S`` with steps
``θ ← θ − λ (JᵀJ)⁻¹ Jᵀ L``. S does not depend on the bias, so the log-det term drops out of the
gradient; and a single-sample JᵀJ is rank-deficient (one sample cannot tell a bias from a turn).
We therefore run the Gauss–Newton step *recursively*: the normal matrix A = Σ Jᵀ S⁻¹ J is
accumulated with exponential forgetting (memory ``*_forget_s``) above a prior floor
(``*_bias_sigma``), and each step is ``b ← b − A⁻¹ Jᵀ S⁻¹ y(b)`` (λ = 1). This is recursive least
squares: exact for a linear residual, one Gauss–Newton iteration per sample for a nonlinear one.

Accelerometer: in quasi-static intervals only, the residual is the full specific force against
predicted gravity, ``y = (a − b) − g·g_p``, weighted by the innovation covariance of eq. 4.14
across gravity and by the accelerometer noise along it; J = −I.

Magnetometer: the residual is eq. 4.19's — the field now against the field some turn ago carried
by the gyroscope, both with the bias removed: ``y = (m_k − b) − R_Δᵀ (m_j − b)``, so
``J = −(I − R_Δᵀ)``. It is independent of the orientation estimate: a hard-iron offset fixed to the
sensor (a magnet on the board, a phone) shows up as soon as the sensor turns, while the Earth's
field turns with the world. Pairs are taken a turn of ``mag_bias_angle`` apart (consecutive
samples turn too little to see anything through the noise). Huber weights limit the pull of
world-fixed disturbances, which violate the model. The estimate is *applied* only in the directions it has
determined (weight (I + (cov/σ_a²)²)⁻¹, σ_a = ``mag_bias_apply_sigma``: a segment that turns about
one axis leaves the offset along that axis unobservable) and only once it differs significantly
from the applied value (a χ² test) by more than ``mag_bias_min_change`` — otherwise a wandering estimate would add
heading noise in clean fields, where the raw field *is* the heading reference. From the first
such change on, the applied offset follows the estimate (a magnet, once seen, may move). A run of
``mag_bias_reset_count`` outlier steps means the offset changed again (the magnet was removed):
the accumulated information is dropped so the estimate re-converges in seconds, not minutes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from imocap.core import rotations as rot
from imocap.core.fusion.params import Ekf2Params


@dataclass
class AccBiasEstimator:
    """Accelerometer bias b [3] (m/s²) by recursive Gauss–Newton in quasi-static intervals."""

    b: np.ndarray = field(default_factory=lambda: np.zeros(3))
    A: np.ndarray = field(default_factory=lambda: np.eye(3) / Ekf2Params().acc_bias_sigma ** 2)
    qs_time: float = 0.0  # s of quasi-static time since the last step

    @classmethod
    def create(cls, p: Ekf2Params) -> AccBiasEstimator:
        return cls(A=np.eye(3) / p.acc_bias_sigma**2)

    def update(
        self,
        acc_lp: np.ndarray,
        g_pred: np.ndarray,
        tilt_var: float,
        usable: bool,
        gravity: float,
        dt: float,
        p: Ekf2Params,
    ) -> None:
        """acc_lp: [3] m/s², low-passed raw (calibrated) specific force; g_pred: [3] unit predicted up
        in the sensor frame; tilt_var: rad², predicted tilt variance (H P Hᵀ); usable: quasi-static
        and not disturbed; gravity: m/s², the gravity magnitude as read (g_avg); dt: s."""
        if not (p.acc_calib and usable):
            self.qs_time = 0.0
            return
        self.qs_time += dt
        if self.qs_time < p.acc_calib_interval_s:
            return
        step_time, self.qs_time = self.qs_time, 0.0
        y = (acc_lp - self.b) - gravity * g_pred
        var_along = p.acc_noise**2 / (2.0 * p.qs_tau)  # noise of the low-passed reading
        var_across = gravity**2 * (tilt_var + p.acc_variance / (2.0 * p.qs_tau))  # eq. 4.14, scaled to m/s²
        gg = np.outer(g_pred, g_pred)
        W = gg / var_along + p.acc_calib_across * (np.eye(3) - gg) / var_across  # S⁻¹ (across: weighted)
        A0 = np.eye(3) / p.acc_bias_sigma**2
        f = np.exp(-step_time / p.acc_bias_forget_s)
        self.A = f * (self.A - A0) + A0 + W  # JᵀS⁻¹J with J = −I
        self.b = self.b + np.linalg.solve(self.A, W @ y)  # b − A⁻¹ Jᵀ S⁻¹ y


@dataclass
class MagBiasEstimator:
    """Magnetometer hard-iron offset: estimate b_est [3] µT with normal matrix A; applied offset b [3]."""

    b_est: np.ndarray = field(default_factory=lambda: np.zeros(3))
    A: np.ndarray = field(default_factory=lambda: np.eye(3) / Ekf2Params().mag_bias_sigma ** 2)
    b: np.ndarray = field(default_factory=lambda: np.zeros(3))
    engaged: bool = False  # a hard-iron change was detected; b follows b_est from then on
    outliers: int = 0  # consecutive steps with Huber-clipped residuals
    anchor_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    anchor_q: np.ndarray = field(default_factory=lambda: rot.identity())  # q_anchor_from_now
    anchor_time: float = 0.0
    has_anchor: bool = False
    changed: bool = False  # True on the sample where the applied offset changed

    @classmethod
    def create(cls, p: Ekf2Params) -> MagBiasEstimator:
        return cls(A=np.eye(3) / p.mag_bias_sigma**2)

    def drop_anchor(self) -> None:
        self.has_anchor = False

    def update(
        self,
        mag: np.ndarray | None,
        q_delta: np.ndarray,
        dt: float,
        p: Ekf2Params,
        long_absent: bool = True,
        mag_dt: float | None = None,
    ) -> None:
        """mag: [3] µT calibrated reading or None (absent/invalid); q_delta: [4] the step's rotation;
        dt: s; long_absent: the field has been missing longer than ``mag_absent_s``; mag_dt: s since the
        previous field sample (None: dt), the period the sample's noise density is integrated over."""
        self.changed = False
        if not p.mag_calib:
            return
        if mag is None:
            if long_absent:
                self.has_anchor = False
            elif self.has_anchor:  # keep turning the anchor until the next field sample
                self.anchor_q = rot.normalize(rot.mul(self.anchor_q, q_delta))
                self.anchor_time += dt
            return
        if not self.has_anchor:
            self.anchor_m, self.anchor_q, self.anchor_time, self.has_anchor = mag.copy(), rot.identity(), 0.0, True
            return
        self.anchor_q = rot.normalize(rot.mul(self.anchor_q, q_delta))
        self.anchor_time += dt
        turn = float(rot.angle(self.anchor_q))
        if turn < p.mag_bias_angle and self.anchor_time < p.mag_bias_max_s:
            return
        if turn >= 0.5 * p.mag_bias_angle:
            self._gauss_newton_step(mag, turn, dt if mag_dt is None else mag_dt, p)
        self.anchor_m, self.anchor_q, self.anchor_time = mag.copy(), rot.identity(), 0.0

    def _gauss_newton_step(self, mag: np.ndarray, turn: float, dt: float, p: Ekf2Params) -> None:
        Rt = rot.to_matrix(self.anchor_q).T  # R_Δᵀ: anchor sensor frame → current sensor frame
        J = -(np.eye(3) - Rt)
        y = (mag - self.b_est) - Rt @ (self.anchor_m - self.b_est)
        n = float(np.linalg.norm(self.anchor_m - self.b_est))
        gyro_var = p.q_variance * self.anchor_time + p.q_scale * turn  # eq. 4.10 summed over the span
        # two noisy samples, gyro error × field, and the world field's own change between the samples
        var = 2.0 * p.mag_noise**2 / dt + n**2 * gyro_var + p.mag_bias_field_var
        e = float(np.linalg.norm(y)) / np.sqrt(var)
        w = 1.0 if e <= p.mag_bias_huber else p.mag_bias_huber / e
        A0 = np.eye(3) / p.mag_bias_sigma**2
        f = np.exp(-self.anchor_time / p.mag_bias_forget_s)
        A = self.A
        if e > p.mag_bias_huber:  # a run of outliers means the offset itself changed: forget the past
            self.outliers += 1
            if self.outliers >= p.mag_bias_reset_count:
                A, w, self.outliers = A0.copy(), 1.0, 0
        else:
            self.outliers = 0
        self.A = f * (A - A0) + A0 + (w / var) * (J.T @ J)
        self.b_est = self.b_est - np.linalg.solve(self.A, (w / var) * (J.T @ y))
        # apply only where the estimate is determined: W = (I + (cov/σ_a²)²)⁻¹ is ≈ I along directions
        # known better than σ_a and ≈ 0 along unobservable ones (the axis a body segment turns about)
        # (the offline calibration's offset, 0 here, is the prior the change is measured from)
        C = np.linalg.inv(self.A) / p.mag_bias_apply_sigma**2  # covariance in units of σ_a²
        W = np.linalg.inv(np.eye(3) + C @ C)  # ≈ I where σ ≪ σ_a, ≈ 0 where σ ≫ σ_a
        b_new = W @ self.b_est
        d = b_new - self.b
        significant = d @ self.A @ d > p.mag_bias_apply_sigmas**2 and np.linalg.norm(d) > p.mag_bias_min_change
        if self.engaged or significant:
            self.engaged = True
            self.b = b_new
            self.changed = True
