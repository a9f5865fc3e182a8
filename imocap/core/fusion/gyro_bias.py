"""Node-side online gyroscope bias estimation in quasi-static intervals, thesis eq. 4.5–4.7.

During a quasi-static interval the true rate is small but not assumed zero. A small EKF has the
true rate ω as its state, predicted from the gyroscope (eq. 4.5): ``ω̃ = mean(ω_cal) − b``; it is
corrected by the measured gravity and field directions, compared with their prediction from the
directions at the start of the interval turned by ``q_Δ = exp(ω̃ T)`` (eq. 4.6, 4.7). The bias is
then ``b = b₀ + (ω̃ − ω_corrected)`` — the thesis' "residual of corrected ω w.r.t. ω̃", low-pass
filtered: the low-pass is the Kalman weighting of this interval's evidence against the bias
known before it (prior b₀, P₀), so it is fast while the bias is unknown and slow once it is.

What we fixed or added, and why (docs/fusion.md):

- The thesis compares consecutive samples. The direction change between two samples at 285 Hz
  is ~1e-4 of the noise for a 0.01 rad/s bias error, so that EKF cannot see the bias. We keep the
  directions at the *start of the interval* and solve the interval as it grows (every
  ``bias_update_s``): the baseline grows with T and the rate resolution with 1/T
  (≈3e-5 rad/s after 30 s on BROAD's accelerometer).
- A pseudo-measurement "the net turn over the interval is 0 ± ``qs_angle_sigma``" makes the
  axis about gravity observable when the field is unusable (no magnetometer, or disturbed). It is
  loosened by the sway the gyroscope itself shows (its deviation beyond white noise): a still
  sensor on a table gets a tight prior, a swaying head a loose one — otherwise a slow head turn
  during "quasi-static" standing is taken for bias (measured: 10 mrad/s errors on synthetic sway).
- The field is used only while its norm stays within ``bias_mag_norm_tol`` of its value at the
  interval's start (a magnet moving near a still sensor would otherwise read as a turn).
- The detector notices motion ~2·qs_tau after it starts; a re-solve closer than
  ``bias_end_guard_s`` to the interval's end has seen the onset's turn and is undone.
- Between intervals the bias variance grows as a random walk (``bias_random_walk``); the bias
  itself is never changed during motion (as in the thesis) unless ``bias_motion_tau`` > 0
  (:func:`motion_bias_step`, an option measured in docs/fusion.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from imocap.core import rotations as rot
from imocap.core.fusion.params import Ekf2Params


def skew(v: np.ndarray) -> np.ndarray:
    """[v]× with [v]× w = v × w. v: [3] → [3, 3]."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def interval_rate_update(
    omega_prior: np.ndarray,
    P_prior: np.ndarray,
    T: float,
    vectors: list[tuple[np.ndarray, np.ndarray, float]],
    angle_sigma: float,
    iterations: int = 3,
    sway_var: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 4.6/4.7 solved for the mean true rate over an interval of length T.

    omega_prior: [3] rad/s, ω̃ of eq. 4.5; P_prior: [3, 3] (rad/s)²; vectors: (v_start, v_now,
    sigma) per reference vector — unit directions in the sensor frame at the start of the interval
    and now, sigma the 1-σ per-axis noise of each direction; angle_sigma: rad, 1-σ of the net turn
    (pseudo-measurement ω = 0); sway_var: (rad/s)², variance a swaying body adds to that
    pseudo-measurement (0 for a still sensor). Returns (ω_corrected [3], its covariance [3, 3]).

    A world-fixed vector seen by a sensor that turned by θ = ω T reads
    ``v_pred(ω) = q_Δ* ⊗ v_start ⊗ q_Δ`` (eq. 4.6/4.7), and v_pred(ω_l + δ) ≈ v_pred(ω_l) +
    [v_pred(ω_l)]× δ T. The update is the maximum a posteriori ω, found by Gauss–Newton
    iterations from the prior (an iterated EKF update): over a long interval a bias error turns
    the prior's predicted directions far enough (0.01 rad/s × 30 s = 0.3 rad) that one
    linearisation is not enough.
    """
    info0 = np.linalg.inv(P_prior)
    omega = np.array(omega_prior, dtype=float)
    P_post = P_prior
    for _ in range(max(iterations, 1)):
        info = info0.copy()
        grad = info0 @ (omega_prior - omega)
        q_delta = rot.from_rotvec(omega * T)
        for v_start, v_now, sigma in vectors:
            v_pred = rot.rotate(rot.conj(q_delta), v_start)
            H = skew(v_pred) * T
            w = 1.0 / (2.0 * sigma**2)  # both directions are noisy
            info += w * H.T @ H
            grad += w * H.T @ (v_now - v_pred)
        if angle_sigma > 0:  # pseudo-measurement: the mean true rate is 0 ± √((angle_sigma/T)² + sway)
            w = 1.0 / ((angle_sigma / T) ** 2 + sway_var)
            info += w * np.eye(3)
            grad += w * (0.0 - omega)
        P_post = np.linalg.inv(info)
        omega = omega + P_post @ grad
    return omega, P_post


@dataclass
class GyroBiasEstimator:
    """Per-sensor bias b [3] rad/s with covariance P [3, 3] (rad/s)²; see the module docstring."""

    b: np.ndarray = field(default_factory=lambda: np.zeros(3))
    P: np.ndarray = field(default_factory=lambda: np.eye(3) * Ekf2Params().bias_sigma_init ** 2)
    active: bool = False
    T: float = 0.0  # s, length of the current quasi-static interval
    since_update: float = 0.0  # s
    gyr_integral: np.ndarray = field(default_factory=lambda: np.zeros(3))  # rad, ∫ω_cal dt
    b0: np.ndarray = field(default_factory=lambda: np.zeros(3))
    P0: np.ndarray = field(default_factory=lambda: np.eye(3))
    g_lp: np.ndarray = field(default_factory=lambda: np.zeros(3))  # unit, low-passed up direction
    m_lp: np.ndarray = field(default_factory=lambda: np.zeros(3))  # unit, low-passed field direction
    m_norm_lp: float = 0.0  # µT
    lp_started: bool = False
    m_ok: bool = False
    g0: np.ndarray = field(default_factory=lambda: np.zeros(3))
    m0: np.ndarray = field(default_factory=lambda: np.zeros(3))
    m_norm0: float = 0.0
    dev2_max: float = 0.0  # (rad/s)², largest low-passed gyro deviation in the interval (sway evidence)
    b_prev: np.ndarray = field(default_factory=lambda: np.zeros(3))  # bias before the last re-solve
    P_prev: np.ndarray = field(default_factory=lambda: np.eye(3))
    since_solve: float = 1e9  # s since the last re-solve of this interval (1e9: none)

    @classmethod
    def create(cls, p: Ekf2Params, b_init: np.ndarray | None = None) -> GyroBiasEstimator:
        b = np.zeros(3) if b_init is None else np.array(b_init, dtype=float)
        return cls(b=b, P=np.eye(3) * p.bias_sigma_init**2)

    def end_interval(self, p: Ekf2Params) -> None:
        """The quasi-static interval ends. A re-solve less than ``bias_end_guard_s`` before is undone:
        the detector notices motion only ~2·qs_tau after it starts, so that solve has seen the turn
        of its onset and taken it for bias (measured: 0.024 rad/s learnt at a gentle walk onset)."""
        if self.active and self.since_solve < p.bias_end_guard_s:
            self.b, self.P = self.b_prev.copy(), self.P_prev.copy()
        self.active = False

    def update(
        self,
        gyr: np.ndarray,
        acc: np.ndarray | None,
        mag: np.ndarray | None,
        quasi_static: bool,
        gravity: float,
        dt: float,
        p: Ekf2Params,
        mag_long_absent: bool = True,
        gyr_dev2: float = 0.0,
        mag_dt: float | None = None,
    ) -> None:
        """One sample: gyr rad/s [3] (calibrated), acc m/s² [3] or None (invalid), mag µT [3] or None;
        gravity: m/s², gravity magnitude as read (scales the direction noise); dt: s;
        mag_long_absent: the field has been absent longer than ``mag_absent_s``; gyr_dev2: (rad/s)²,
        the quasi-static detector's low-passed squared gyro deviation (evidence of sway); mag_dt: s since
        the previous field sample (None: dt; a slower magnetometer's sample stands for several steps)."""
        self.P = self.P + np.eye(3) * (p.bias_random_walk**2 * dt)
        if acc is None:
            self.end_interval(p)
            return
        alpha = 1.0 - np.exp(-dt / p.bias_vec_tau)
        g_unit = acc / np.linalg.norm(acc)
        if not self.lp_started:
            self.g_lp, self.lp_started = g_unit.copy(), True
            self.m_ok = mag is not None
            if mag is not None:
                self.m_norm_lp = float(np.linalg.norm(mag))
                self.m_lp = mag / self.m_norm_lp
        else:
            self.g_lp = self.g_lp + alpha * (g_unit - self.g_lp)
            self.g_lp /= np.linalg.norm(self.g_lp)
            if mag is None:
                if mag_long_absent:  # a short absence (slower magnetometer) keeps the field low-pass
                    self.m_ok = False
            elif not self.m_ok:
                self.m_norm_lp = float(np.linalg.norm(mag))
                self.m_lp, self.m_ok = mag / self.m_norm_lp, True
            else:
                n = float(np.linalg.norm(mag))
                alpha_m = alpha if mag_dt is None or mag_dt == dt else 1.0 - np.exp(-mag_dt / p.bias_vec_tau)
                self.m_norm_lp += alpha_m * (n - self.m_norm_lp)
                self.m_lp = self.m_lp + alpha_m * (mag / n - self.m_lp)
                self.m_lp /= np.linalg.norm(self.m_lp)
        if not quasi_static:
            self.end_interval(p)
            return
        if not self.active:  # a quasi-static interval starts: remember directions and prior
            self.active = True
            self.T = 0.0
            self.since_update = 0.0
            self.gyr_integral = np.zeros(3)
            self.b0, self.P0 = self.b.copy(), self.P.copy()
            self.g0 = self.g_lp.copy()
            self.m0 = self.m_lp.copy()
            self.m_norm0 = self.m_norm_lp if self.m_ok else 0.0
            self.dev2_max = gyr_dev2
            self.since_solve = 1e9
            return
        self.T += dt
        self.since_solve += dt
        self.dev2_max = max(self.dev2_max, gyr_dev2)
        self.since_update += dt
        self.gyr_integral = self.gyr_integral + gyr * dt
        if self.since_update < p.bias_update_s:
            return
        self.since_update = 0.0
        self.b_prev, self.P_prev, self.since_solve = self.b.copy(), self.P.copy(), 0.0
        T = self.T
        omega_prior = self.gyr_integral / T - self.b0  # eq. 4.5, averaged over the interval
        P_prior = self.P0 + np.eye(3) * (p.gyro_noise**2 / T)
        sig_g = (p.acc_noise / gravity) / np.sqrt(2.0 * p.bias_vec_tau)
        vectors = [(self.g0, self.g_lp, sig_g)]
        if self.m_ok and self.m_norm0 > 0 and abs(self.m_norm_lp / self.m_norm0 - 1.0) < p.bias_mag_norm_tol:
            sig_m = (p.mag_noise / self.m_norm0) / np.sqrt(2.0 * p.bias_vec_tau)
            vectors.append((self.m0, self.m_lp, sig_m))
        # sway: gyro deviation beyond its noise is true motion; its mean over T has variance ≈ rms²·2τ/T
        sway = max(self.dev2_max / 3.0 - p.gyro_noise**2 / dt, 0.0) * 2.0 * p.qs_tau / T
        omega_post, P_post = interval_rate_update(omega_prior, P_prior, T, vectors, p.qs_angle_sigma, sway_var=sway)
        self.b = self.b0 + (omega_prior - omega_post)
        self.P = P_post


def motion_bias_step(b: np.ndarray, q: np.ndarray, dth: np.ndarray, p: Ekf2Params) -> np.ndarray:
    """Gyro bias during motion (option; VQF estimates it, the thesis forbids it): the new bias [3] rad/s.

    b: [3] rad/s, current bias; q: [4] q_world_from_sensor after the correction; dth: [3] rad, the
    fused correction of this step (world frame, applied as exp(dth) ⊗ q_pred). A bias error e turns
    the prediction by R e dt per step and the accelerometer takes it back, so the tilt part of the
    correction, turned into the sensor frame, is −e dt on average: the bias moves by −Rᵀ dth_tilt / τ
    (an integral feedback with time constant τ = ``bias_motion_tau``, as Mahony's filter has). Only the
    tilt (world x, y) part: heading corrections come from a field that may be disturbed. Called only
    outside quasi-static intervals and once converged; mirrored in the fast path (ekf2.py, step 6).
    """
    e = rot.rotate(rot.conj(q), np.array([dth[0], dth[1], 0.0]))
    return b - e / p.bias_motion_tau
