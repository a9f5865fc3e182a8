"""EKF#2, the readable reference: one sensor, one sample at a time, plain numpy.

This is the documentation of the algorithm in code; the compiled, sensor-batched fast path
(ekf2.py) is tested against it sample by sample. Per sample, in order:

1. time and input checks (flags.py): a time stamp that does not advance leaves the state
   untouched; a gap inflates the covariance and restarts every window; an invalid gyroscope
   sample is replaced by the last valid one with extra process noise; an invalid accelerometer
   or magnetometer sample is skipped.
1b. throughput mode only (``correction_rate_hz`` > 0, correction_window.py): the sample is
   integrated into the open window; steps 2–7 run once the window is full, on the window as one
   sample; the samples before get the last correction carried by the gyro.
2. node side (§4.5.3): quasi-static detection (quasi_static.py) and the gyro-bias EKF of
   eq. 4.5–4.7 (gyro_bias.py).
3. prediction (eq. 4.8–4.10): ``q⁻ = q ⊗ exp(ω̄ dt)`` with ω̄ the averaged bias-corrected rate;
   ``P⁻ = P + Q`` (world-frame error, F = I).
4. accelerometer correction (eq. 4.11–4.17) with the adaptive covariance of eq. 4.12 while
   converging and 4.13 after, on the online-calibrated reading ``a − b_a``; after convergence the
   measurement is the gyro-carried average of the specific force (acc_update.AccPrefilter).
5. magnetometer correction (its reading first turned forward by the gyro over ``mag_delay``):
   reference gate and 4.19/4.21 evidence (mag_reference.py), adaptive
   covariance eq. 4.20/4.21, heading update (mag_update.py), on ``m − b_m``.
6. fusion of both corrections by information weighting (eq. 4.22–4.23, corrected), applied
   multiplicatively and renormalised.
7. online calibration (eq. 4.18): accelerometer bias in quasi-static intervals, magnetometer
   hard-iron offset from the 4.19 residual (online_calibration.py).
"""

from __future__ import annotations

import numpy as np

from imocap.core import rotations as rot
from imocap.core.fusion.acc_update import (
    AccPrefilter,
    acc_update,
    predicted_gravity,
    tilt_residual,
    tilt_residual_linear,
)
from imocap.core.fusion.adaptive_covariance import acc_density, acc_density_converging
from imocap.core.fusion.correction_window import CorrectionWindow
from imocap.core.fusion.flags import STATE, Flag
from imocap.core.fusion.gyro_bias import GyroBiasEstimator, motion_bias_step
from imocap.core.fusion.information_fusion import fuse
from imocap.core.fusion.mag_latency import MagLatency
from imocap.core.fusion.mag_reference import MagReference
from imocap.core.fusion.mag_update import field_update_3d, heading_residual, heading_update
from imocap.core.fusion.online_calibration import AccBiasEstimator, MagBiasEstimator
from imocap.core.fusion.params import DEFAULT, Ekf2Params
from imocap.core.fusion.process_noise import predict_covariance, process_variance
from imocap.core.fusion.quasi_static import QuasiStaticDetector
from imocap.core.fusion.state import window_samples


def _valid(v: np.ndarray | None, full_range: float, min_norm: float) -> bool:
    """A reading is usable if finite, not saturated (|axis| < 0.99·range) and not near zero norm."""
    if v is None or not np.all(np.isfinite(v)):
        return False
    return bool(np.max(np.abs(v)) < 0.99 * full_range and np.linalg.norm(v) >= min_norm)


class Ekf2Reference:
    """EKF#2 for one sensor. ``step`` returns (q_world_from_sensor [4], P [3, 3] rad², gyro bias [3], flags)."""

    def __init__(self, params: Ekf2Params = DEFAULT, rate_hz: float = 100.0, gyr_bias_init: np.ndarray | None = None):
        p = params
        self.p = p
        self.dt_nom = 1.0 / rate_hz
        self.q = rot.identity()
        self.P = np.eye(3) * p.init_sigma**2
        self.gyr_prev: np.ndarray | None = None
        self.t_prev: int | None = None
        self.converged = False
        self.conv_za = np.zeros(2)  # rad, low-passed tilt residual while converging
        self.conv_zm = 0.0  # rad, low-passed heading residual while converging
        self.conv_age = 0.0  # s, converging this long
        self.mag_seen = False
        self.g_ref = p.gravity  # m/s², gravity magnitude as this accelerometer reads it (thesis' g_avg)
        self.qs = QuasiStaticDetector()
        self.bias = GyroBiasEstimator.create(p, gyr_bias_init)
        self.acc_pre = AccPrefilter()
        self.acc_cal = AccBiasEstimator.create(p)
        self.mag_cal = MagBiasEstimator.create(p)
        self.mag_ref = MagReference()
        self.mag_lat = MagLatency.create(p)
        self.m_prev: np.ndarray | None = None  # EKF#1: previous unit field (reference reset)
        self.mag_absent = 0.0  # s since the last valid field sample
        self.k = int(window_samples(rate_hz, p))  # samples per correction (correction_window.py)
        self.window = CorrectionWindow()
        self.window_flags = int(Flag.CONVERGING)  # state flags of the last correction (none yet: converging)

    def step(
        self, gyr: np.ndarray, acc: np.ndarray, mag: np.ndarray | None, t_ns: int | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """One sample: gyr rad/s [3], acc m/s² [3], mag µT [3] or None (all calibrated), t_ns hub time."""
        p = self.p
        flags = 0
        # 1. time
        dt = self.dt_nom
        if t_ns is not None:
            if self.t_prev is not None:
                dt = (int(t_ns) - self.t_prev) * 1e-9
                if dt <= 0.0:
                    return self.q.copy(), self.P.copy(), self.bias.b.copy(), int(Flag.TIME_BACKWARDS)
            self.t_prev = int(t_ns)
        gap = dt > p.gap_factor * self.dt_nom
        if gap:
            flags |= Flag.TIME_GAP
        elif abs(dt / self.dt_nom - 1.0) > p.rate_tolerance:
            flags |= Flag.RATE_CHANGE
        # 1. input checks
        gyr = np.asarray(gyr, dtype=float)
        acc = np.asarray(acc, dtype=float)
        mag = None if mag is None else np.asarray(mag, dtype=float)
        gyr_ok = _valid(gyr, p.gyr_range, 0.0)
        acc_ok = _valid(acc, p.acc_range, p.acc_min_norm)
        mag_ok = _valid(mag, p.mag_range, p.mag_min_norm)
        extra_q = 0.0
        if gyr_ok:
            w_now = gyr
        else:
            flags |= Flag.GYR_INVALID
            w_now = self.gyr_prev if self.gyr_prev is not None else np.zeros(3)
            extra_q += (p.gap_rate_sigma * dt) ** 2
        w_prev = self.gyr_prev if self.gyr_prev is not None else w_now
        if gap:
            extra_q += (p.gap_rate_sigma * (dt - self.dt_nom)) ** 2
            self.qs.reset()
            self.bias.end_interval(p)
            self.mag_cal.drop_anchor()
            self.mag_ref.restart_smoothing()
            self.m_prev = None
            self.acc_pre.reset()
            self.mag_lat.ok = False
        w = 0.5 * (w_now + w_prev) if p.rate_average else w_now  # the rate integrated (eq. 4.8)
        if gyr_ok:
            self.gyr_prev = w_now
        # 1b. throughput mode: integrate this sample into the window; correct once it is full
        sample_flags = int(flags)
        window = None
        if self.k > 1:
            self.window.add(
                w_now,
                w - self.bias.b,
                acc if acc_ok else None,
                mag if mag_ok else None,
                dt,
                extra_q,
                self.acc_cal.b,
                self.mag_cal.b,
                p,
            )
            sample_flags |= (0 if acc_ok else Flag.ACC_INVALID) | (0 if mag_ok else Flag.MAG_INVALID)
            if self.window.n < self.k:
                q, P = self.window.carry(self.q, self.P)
                return q, P, self.bias.b.copy(), int(sample_flags | self.window_flags)
            window = self.window.close(self.dt_nom * self.k, self.acc_cal.b, self.mag_cal.b)
            dt, w_now, acc, mag = window.dt, window.gyr, window.acc, window.mag
            gyr_ok = True  # held samples are in the window's variance
            acc_ok = _valid(acc, p.acc_range, p.acc_min_norm)
            mag_ok = _valid(mag, p.mag_range, p.mag_min_norm)
            flags = 0
        # s this field sample stands for: the time since the previous one (a slower magnetometer's
        # sample covers several gyro steps), not the gyro step dt; after a long absence just dt
        dt_m = dt + self.mag_absent if self.mag_absent <= p.mag_absent_s else dt
        self.mag_absent = 0.0 if mag_ok else self.mag_absent + dt
        long_absent = self.mag_absent > p.mag_absent_s
        # 2. node side: quasi-static detection, gravity magnitude, gyro bias (eq. 4.5–4.7)
        quasi_static = False
        if gyr_ok and acc_ok:
            quasi_static = self.qs.update(w_now, acc, self.bias.b, dt, p, float(np.max(np.diag(self.bias.P))))
        else:
            self.qs.reset()
        if quasi_static:
            flags |= Flag.QUASI_STATIC
            g_read = float(np.linalg.norm(self.qs.acc_mean - self.acc_cal.b))
            self.g_ref += (1.0 - np.exp(-dt / p.gravity_tau)) * (g_read - self.g_ref)
        self.bias.update(
            w_now,
            acc if acc_ok else None,
            mag if mag_ok else None,
            quasi_static,
            self.g_ref,
            dt,
            p,
            long_absent,
            self.qs.gyr_dev2,
            dt_m,
        )
        # 3. prediction (eq. 4.8–4.10)
        if window is None:
            omega = w - self.bias.b
            omega_norm = float(np.linalg.norm(omega))
            q_delta = rot.from_rotvec(omega * dt)
            q_var = process_variance(omega_norm, dt, p) + extra_q
        else:
            q_delta, omega_norm, q_var = window.dq, window.omega_norm, window.qvar
        q_pred = rot.normalize(rot.mul(self.q, q_delta))
        P_pred = predict_covariance(self.P, q_var)
        z_conv_a: np.ndarray | None = None  # residuals seen while converging
        z_conv_m: float | None = None
        if not self.converged:  # high gain while converging: the prediction is not trusted
            P_pred = P_pred.copy()
            np.fill_diagonal(P_pred, np.maximum(np.diag(P_pred), p.converge_floor**2))
        # the magnetometer lags the gyroscope: estimate the lag (mag_latency.py), turn the reading forward
        w_c = w_now - self.bias.b
        lag = self.mag_lat.update(mag - self.mag_cal.b if mag_ok else None, w_c, q_delta, dt, p, long_absent, dt_m)
        if mag_ok and lag > 0.0:
            mag = rot.rotate(rot.conj(rot.from_rotvec(w_c * lag)), mag)
        g_pred = predicted_gravity(q_pred)
        tilt_var = max(P_pred[0, 0], P_pred[1, 1])
        # 4. accelerometer (eq. 4.11–4.17, adaptive covariance eq. 4.12 / 4.13)
        dth_a, P_a = np.zeros(3), P_pred
        acc_unit = None
        acc_disturbed = False
        if acc_ok:
            a_c = acc - self.acc_cal.b
            a_norm = float(np.linalg.norm(a_c))
            acc_unit = a_c / a_norm
            _, innov_raw = tilt_residual_linear(q_pred, a_c, self.g_ref)
            a_lp = self.acc_pre.update(a_c, q_delta, float(innov_raw), dt, p.acc_prefilter_tau)
            if self.converged and not p.ekf1_mode:  # eq. 4.13 on the low-passed evidence; linear residual
                density = float(acc_density(self.acc_pre.e_lp, np.sqrt(tilt_var), p))
                if p.acc_linear_residual:
                    z_a, _ = tilt_residual_linear(q_pred, a_lp, self.g_ref)
                else:  # eq. 4.11 as written (unit vector), kept for comparison
                    z_a, _ = tilt_residual(q_pred, a_lp / np.linalg.norm(a_lp))
            else:  # eq. 4.12; exact-angle residual of the unit reading (converges from any start)
                density = float(acc_density_converging(a_norm, self.g_ref, p))
                z_a, _ = tilt_residual(q_pred, acc_unit)
                z_conv_a = z_a
            acc_disturbed = density > p.acc_variance
            dth_a, P_a = acc_update(P_pred, z_a, density / dt)
        else:
            flags |= Flag.ACC_INVALID
            self.acc_pre.carry(q_delta)
        if acc_disturbed:
            flags |= Flag.ACC_DISTURBED
        # 5. magnetometer (eq. 4.19–4.21, reference gate, heading update)
        dth_m, P_m = np.zeros(3), P_pred
        heading_from_mag = False
        m_c = mag - self.mag_cal.b if mag_ok else None
        if m_c is not None and np.linalg.norm(m_c) < p.mag_min_norm:
            m_c = None
        if m_c is not None and p.ekf1_mode:
            # EKF#1: full 3-D update against m_n = [0, √(m_x² + m_y²), m_z] from the previous field (reset)
            self.mag_seen = True
            m_unit = m_c / np.linalg.norm(m_c)
            if self.m_prev is None:
                self.m_prev = m_unit
            v = rot.rotate(q_pred, self.m_prev)
            m_ref = np.array([0.0, np.hypot(v[0], v[1]), v[2]])
            u = rot.rotate(q_pred, m_unit)
            z_conv_m = float(np.arctan2(u[0], u[1]))
            dth_m, P_m = field_update_3d(P_pred, q_pred, m_unit, m_ref, p.mag_variance / dt_m)
            self.m_prev = m_unit
            heading_from_mag = True
        elif m_c is not None:
            self.mag_seen = True
            obs = self.mag_ref.observe(m_c, acc_unit, g_pred, q_delta, omega_norm, dt_m, p, self.converged)
            if obs.disturbed:
                flags |= Flag.MAG_DISTURBED
            if obs.use:
                m_unit = m_c / np.linalg.norm(m_c)
                z_m, H_m, h2 = heading_residual(q_pred, m_unit, self.mag_ref.psi_ref)
                if p.mag_heading_only:  # correct heading only; a tilt error is not inferred from the field
                    H_m = np.array([0.0, 0.0, 1.0])
                if obs.ref_reset:  # keep heading continuous: the smoothed new field's heading becomes the reference
                    u_fast = rot.rotate(q_pred, self.mag_ref.m_fast)
                    self.mag_ref.psi_ref = float(np.arctan2(u_fast[0], u_fast[1]))
                    z_m = 0.0
                    flags |= Flag.MAG_REF_RESET
                z_conv_m = z_m
                if h2 > 1e-2:  # a near-vertical field has no usable horizontal direction
                    dth_m, P_m = heading_update(P_pred, z_m, H_m, obs.density / (dt_m * h2))
                    heading_from_mag = True
        else:  # absent (NaN) or invalid: carry the smoothed fields for a short while, then restart
            flags |= Flag.MAG_INVALID
            if long_absent:
                self.mag_ref.restart_smoothing()
                self.m_prev = None
            else:
                self.mag_ref.carry(q_delta)
                if self.m_prev is not None:
                    v = rot.rotate(rot.conj(q_delta), self.m_prev)
                    self.m_prev = v / np.linalg.norm(v)
        if not heading_from_mag:
            flags |= Flag.HEADING_GYRO_ONLY
        # 6. fusion (eq. 4.22–4.23) and renormalisation
        dth, self.P = fuse(P_pred, dth_a, P_a, dth_m, P_m)
        self.q = rot.normalize(rot.mul(rot.from_rotvec(dth), q_pred))
        tilt_sigma = np.sqrt(max(self.P[0, 0], self.P[1, 1]))
        if not self.converged:  # converged once the low-passed residuals are small (or after converge_max_s)
            a_c = 1.0 - np.exp(-dt / p.converge_s)
            first = self.conv_age == 0.0
            if z_conv_a is not None:
                self.conv_za = z_conv_a.copy() if first else self.conv_za + a_c * (z_conv_a - self.conv_za)
            if z_conv_m is not None:  # heading residuals come once per field sample (dt_m apart)
                a_m = 1.0 - np.exp(-dt_m / p.converge_s)
                self.conv_zm = z_conv_m if first else self.conv_zm + a_m * (z_conv_m - self.conv_zm)
            self.conv_age += dt
            small = np.max(np.abs(self.conv_za)) < p.converge_sigma and abs(self.conv_zm) < p.converge_sigma
            if (small and self.conv_age >= 2.0 * p.converge_s) or self.conv_age >= p.converge_max_s:
                self.converged = True
        elif tilt_sigma > 3.0 * p.converge_sigma:  # lost (e.g. a long gap): converge again
            self.converged = False
            self.conv_age = 0.0
        if not self.converged:
            flags |= Flag.CONVERGING
        if p.bias_motion_tau > 0.0 and self.converged and not quasi_static:  # option: bias during motion
            self.bias.b = motion_bias_step(self.bias.b, self.q, dth, p)
        # 7. online calibration (eq. 4.18)
        self.acc_cal.update(
            self.qs.acc_mean,
            predicted_gravity(self.q),
            tilt_var,
            quasi_static and not acc_disturbed,
            self.g_ref,
            dt,
            p,
        )
        self.mag_cal.update(mag if mag_ok else None, q_delta, dt, p, long_absent, dt_m)
        if self.mag_cal.changed:
            self.mag_ref.restart_smoothing()
        if window is not None:
            self.window_flags = int(flags & STATE)
            flags = sample_flags | (flags & (STATE | Flag.MAG_REF_RESET))
        return self.q.copy(), self.P.copy(), self.bias.b.copy(), int(flags)
