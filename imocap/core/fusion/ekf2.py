"""EKF#2, the fast path: all sensors of a block batched in one compiled loop (numba).

The algorithm is exactly that of ekf2_reference.py (read that one to understand it); a test holds
the two equal sample by sample. What differs is only how it is computed:

- the state is packed structure-of-arrays, ``X [n_rows, S]`` (state.py), and inputs are
  transposed to ``[T, 3, S]``, so the loops over sensors have unit stride;
- the accelerometer and magnetometer corrections are applied as one joint update in sequential
  form (acc, then heading on the acc-corrected covariance, both linearised at the prediction),
  which is algebraically identical to the corrected information fusion of eq. 4.22–4.23 but
  needs no 3×3 inverses;
- 3×3 algebra is written out in scalars (no allocation per sample);
- rare events (solving a quasi-static interval, a Gauss–Newton calibration step) call small
  helper functions.

Why numba: a numpy version batched over sensors spends ~1 µs per array operation whatever S is,
and one filter step needs a few hundred of them — ~0.3 ms per step, i.e. 0.2 M sensor-samples/s
for 60 sensors, against the 15 M/s target (measured: docs/fusion.md, "Speed"). Compiled with
``cache=True``, the first call in a fresh environment takes a few seconds.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numba as nb
import numpy as np

from imocap.core.fusion.flags import Flag
from imocap.core.fusion.params import DEFAULT, Ekf2Params, param_index, params_array
from imocap.core.fusion.state import OFFSETS, Ekf2State

# --- row offsets of the packed state (compile-time constants) --------------------------------
_Q = OFFSETS["q"]
_P = OFFSETS["P"]
_GPREV = OFFSETS["gyr_prev"]
_HAS_GPREV = OFFSETS["has_gyr_prev"]
_HAS_T = OFFSETS["has_t_prev"]
_CONV = OFFSETS["converged"]
_CONV_ZA = OFFSETS["conv_za"]
_CONV_ZM = OFFSETS["conv_zm"]
_CONV_AGE = OFFSETS["conv_age"]
_MAG_SEEN = OFFSETS["mag_seen"]
_MAG_ABS = OFFSETS["mag_absent"]
_DT_NOM = OFFSETS["dt_nom"]
_GREF = OFFSETS["g_ref"]
_ALP = OFFSETS["acc_lp"]
_ALP_OK = OFFSETS["acc_lp_ok"]
_AE = OFFSETS["acc_e_lp"]
_QS_GM = OFFSETS["qs_gyr_mean"]
_QS_AM = OFFSETS["qs_acc_mean"]
_QS_GD = OFFSETS["qs_gyr_dev2"]
_QS_AD = OFFSETS["qs_acc_dev2"]
_QS_ST = OFFSETS["qs_steady"]
_QS_ON = OFFSETS["qs_started"]
_BG = OFFSETS["bg"]
_BG_P = OFFSETS["bg_P"]
_BG_ACT = OFFSETS["bg_active"]
_BG_T = OFFSETS["bg_T"]
_BG_SINCE = OFFSETS["bg_since"]
_BG_INT = OFFSETS["bg_int"]
_BG_B0 = OFFSETS["bg_b0"]
_BG_P0 = OFFSETS["bg_P0"]
_BG_GLP = OFFSETS["bg_g_lp"]
_BG_MLP = OFFSETS["bg_m_lp"]
_BG_MN = OFFSETS["bg_m_norm_lp"]
_BG_LPON = OFFSETS["bg_lp_started"]
_BG_MOK = OFFSETS["bg_m_ok"]
_BG_G0 = OFFSETS["bg_g0"]
_BG_M0 = OFFSETS["bg_m0"]
_BG_MN0 = OFFSETS["bg_m_norm0"]
_BA = OFFSETS["ba"]
_BA_A = OFFSETS["ba_A"]
_BA_T = OFFSETS["ba_qs_time"]
_BM_EST = OFFSETS["bm_est"]
_BM_A = OFFSETS["bm_A"]
_BM = OFFSETS["bm"]
_BM_ENG = OFFSETS["bm_engaged"]
_BM_OUT = OFFSETS["bm_outliers"]
_BM_AM = OFFSETS["bm_anchor_m"]
_BM_AQ = OFFSETS["bm_anchor_q"]
_BM_AT = OFFSETS["bm_anchor_time"]
_BM_HAS = OFFSETS["bm_has_anchor"]
_MR_READY = OFFSETS["mr_ready"]
_MR_IT = OFFSETS["mr_init_time"]
_MR_INS = OFFSETS["mr_init_norm_sum"]
_MR_IDS = OFFSETS["mr_init_dip_sum"]
_MR_IC = OFFSETS["mr_init_count"]
_MR_NREF = OFFSETS["mr_n_ref"]
_MR_DREF = OFFSETS["mr_dip_ref"]
_MR_PSI = OFFSETS["mr_psi_ref"]
_MR_SOK = OFFSETS["mr_smooth_ok"]
_MR_MF = OFFSETS["mr_m_fast"]
_MR_MS = OFFSETS["mr_m_slow"]
_MR_NF = OFFSETS["mr_n_fast"]
_MR_IS = OFFSETS["mr_incl_slow"]
_MR_REJ = OFFSETS["mr_reject_time"]
_MR_CN = OFFSETS["mr_cand_norm"]
_MR_CD = OFFSETS["mr_cand_dip"]
_MR_CT = OFFSETS["mr_cand_time"]

_PI = namedtuple("ParamIndex", list(param_index()))(**param_index())  # field positions in the params vector

_F_QS = int(Flag.QUASI_STATIC)
_F_ACC_D = int(Flag.ACC_DISTURBED)
_F_MAG_D = int(Flag.MAG_DISTURBED)
_F_GYRO_ONLY = int(Flag.HEADING_GYRO_ONLY)
_F_GYR_INV = int(Flag.GYR_INVALID)
_F_ACC_INV = int(Flag.ACC_INVALID)
_F_MAG_INV = int(Flag.MAG_INVALID)
_F_BACK = int(Flag.TIME_BACKWARDS)
_F_GAP = int(Flag.TIME_GAP)
_F_RATE = int(Flag.RATE_CHANGE)
_F_CONV = int(Flag.CONVERGING)
_F_RESET = int(Flag.MAG_REF_RESET)

_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}


# --- small scalar helpers ----------------------------------------------------------------------
@nb.njit(inline="always", **_JIT)
def _qmul(aw, ax, ay, az, bw, bx, by, bz):
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


@nb.njit(inline="always", **_JIT)
def _rotate(qw, qx, qy, qz, vx, vy, vz):
    """v + w t + u × t with t = 2 u × v (same formula as rotations.rotate)."""
    tx = 2.0 * (qy * vz - qz * vy)
    ty = 2.0 * (qz * vx - qx * vz)
    tz = 2.0 * (qx * vy - qy * vx)
    return (
        vx + qw * tx + (qy * tz - qz * ty),
        vy + qw * ty + (qz * tx - qx * tz),
        vz + qw * tz + (qx * ty - qy * tx),
    )


@nb.njit(inline="always", **_JIT)
def _expmap(x, y, z):
    """rotations.from_rotvec for one rotation vector (same small-angle branch)."""
    a = math.sqrt(x * x + y * y + z * z)
    h = 0.5 * a
    if a < 1e-6:
        k = 0.5 - a * a / 48.0
    else:
        k = math.sin(h) / a
    return math.cos(h), k * x, k * y, k * z


@nb.njit(inline="always", **_JIT)
def _normalize4(w, x, y, z):
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if n > 1e-12:
        return w / n, x / n, y / n, z / n
    return 1.0, 0.0, 0.0, 0.0


@nb.njit(inline="always", **_JIT)
def _angle_vec(ax, ay, az, bx, by, bz):
    """Angle between two 3-vectors, atan2(|a × b|, a·b)."""
    cx = ay * bz - az * by
    cy = az * bx - ax * bz
    cz = ax * by - ay * bx
    return math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), ax * bx + ay * by + az * bz)


@nb.njit(inline="always", **_JIT)
def _wrap(a):
    """Angle wrapped to (−π, π], as np.angle(exp(1j·a))."""
    return math.atan2(math.sin(a), math.cos(a))


@nb.njit(**_JIT)
def _inv3(M):
    """Inverse of a 3×3 matrix (rare paths only)."""
    return np.linalg.inv(M)


@nb.njit(**_JIT)
def _solve_interval(X, s, T, pv_gyro_noise, pv_acc_noise, pv_gravity, pv_vec_tau, pv_mag_noise, pv_norm_tol, pv_angle):
    """gyro_bias.interval_rate_update for sensor s (3 Gauss–Newton iterations); writes bg and bg_P."""
    P0 = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            P0[i, j] = X[_BG_P0 + 3 * i + j, s]
        P0[i, i] += pv_gyro_noise**2 / T
    omega_prior = np.empty(3)
    for i in range(3):
        omega_prior[i] = X[_BG_INT + i, s] / T - X[_BG_B0 + i, s]
    info0 = _inv3(P0)
    n_vec = 1
    m_ok = X[_BG_MOK, s] > 0.5 and X[_BG_MN0, s] > 0.0
    if m_ok and abs(X[_BG_MN, s] / X[_BG_MN0, s] - 1.0) < pv_norm_tol:
        n_vec = 2
    omega = omega_prior.copy()
    P_post = P0
    for _ in range(3):
        info = info0.copy()
        grad = info0 @ (omega_prior - omega)
        qw, qx, qy, qz = _expmap(omega[0] * T, omega[1] * T, omega[2] * T)
        for k in range(n_vec):
            if k == 0:
                o0, o1, sig = _BG_G0, _BG_GLP, (pv_acc_noise / pv_gravity) / math.sqrt(2.0 * pv_vec_tau)
            else:
                o0, o1, sig = _BG_M0, _BG_MLP, (pv_mag_noise / X[_BG_MN0, s]) / math.sqrt(2.0 * pv_vec_tau)
            px, py, pz = _rotate(qw, -qx, -qy, -qz, X[o0, s], X[o0 + 1, s], X[o0 + 2, s])
            H = np.array([[0.0, -pz, py], [pz, 0.0, -px], [-py, px, 0.0]]) * T
            w = 1.0 / (2.0 * sig * sig)
            r = np.array([X[o1, s] - px, X[o1 + 1, s] - py, X[o1 + 2, s] - pz])
            info += w * (H.T @ H)
            grad += w * (H.T @ r)
        if pv_angle > 0.0:
            w = (T / pv_angle) ** 2
            for i in range(3):
                info[i, i] += w
                grad[i] += w * (0.0 - omega[i])
        P_post = _inv3(info)
        omega = omega + P_post @ grad
    for i in range(3):
        X[_BG + i, s] = X[_BG_B0 + i, s] + (omega_prior[i] - omega[i])
        for j in range(3):
            X[_BG_P + 3 * i + j, s] = P_post[i, j]


@nb.njit(**_JIT)
def _acc_calib_step(X, s, step_time, gx, gy, gz, tilt_var, pv):
    """online_calibration.AccBiasEstimator Gauss–Newton step for sensor s (eq. 4.18)."""
    g_pred = np.array([gx, gy, gz])
    b = np.array([X[_BA, s], X[_BA + 1, s], X[_BA + 2, s]])
    a_lp = np.array([X[_QS_AM, s], X[_QS_AM + 1, s], X[_QS_AM + 2, s]])
    grav = X[_GREF, s]
    y = (a_lp - b) - grav * g_pred
    var_along = pv[_PI.acc_noise] ** 2 / (2.0 * pv[_PI.qs_tau])
    var_across = grav**2 * (tilt_var + pv[_PI.acc_variance] / (2.0 * pv[_PI.qs_tau]))
    gg = np.outer(g_pred, g_pred)
    W = gg / var_along + (np.eye(3) - gg) / var_across
    A0 = np.eye(3) / pv[_PI.acc_bias_sigma] ** 2
    f = math.exp(-step_time / pv[_PI.acc_bias_forget_s])
    A = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            A[i, j] = X[_BA_A + 3 * i + j, s]
    A = f * (A - A0) + A0 + W
    b = b + np.linalg.solve(A, W @ y)
    for i in range(3):
        X[_BA + i, s] = b[i]
        for j in range(3):
            X[_BA_A + 3 * i + j, s] = A[i, j]


@nb.njit(**_JIT)
def _mag_calib_step(X, s, mx, my, mz, turn, dt, pv):
    """online_calibration.MagBiasEstimator Gauss–Newton step for sensor s; True if the applied offset changed."""
    aw, ax, ay, az = X[_BM_AQ, s], X[_BM_AQ + 1, s], X[_BM_AQ + 2, s], X[_BM_AQ + 3, s]
    R = np.array(
        [
            [1 - 2 * (ay * ay + az * az), 2 * (ax * ay - aw * az), 2 * (ax * az + aw * ay)],
            [2 * (ax * ay + aw * az), 1 - 2 * (ax * ax + az * az), 2 * (ay * az - aw * ax)],
            [2 * (ax * az - aw * ay), 2 * (ay * az + aw * ax), 1 - 2 * (ax * ax + ay * ay)],
        ]
    )
    Rt = R.T.copy()
    J = -(np.eye(3) - Rt)
    b_est = np.array([X[_BM_EST, s], X[_BM_EST + 1, s], X[_BM_EST + 2, s]])
    m = np.array([mx, my, mz])
    anchor = np.array([X[_BM_AM, s], X[_BM_AM + 1, s], X[_BM_AM + 2, s]])
    y = (m - b_est) - Rt @ (anchor - b_est)
    n = math.sqrt(np.sum((anchor - b_est) ** 2))
    t_anchor = X[_BM_AT, s]
    gyro_var = pv[_PI.q_variance] * t_anchor + pv[_PI.q_scale] * turn
    var = 2.0 * pv[_PI.mag_noise] ** 2 / dt + n * n * gyro_var + pv[_PI.mag_bias_field_var]
    e = math.sqrt(np.sum(y * y)) / math.sqrt(var)
    k_h = pv[_PI.mag_bias_huber]
    w = 1.0 if e <= k_h else k_h / e
    A0 = np.eye(3) / pv[_PI.mag_bias_sigma] ** 2
    f = math.exp(-t_anchor / pv[_PI.mag_bias_forget_s])
    A = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            A[i, j] = X[_BM_A + 3 * i + j, s]
    if e > k_h:  # a run of outliers means the offset itself changed (magnet attached or removed)
        X[_BM_OUT, s] += 1.0
        if X[_BM_OUT, s] >= pv[_PI.mag_bias_reset_count]:
            A = A0.copy()
            w = 1.0
            X[_BM_OUT, s] = 0.0
    else:
        X[_BM_OUT, s] = 0.0
    A = f * (A - A0) + A0 + (w / var) * (J.T @ J)
    b_est = b_est - np.linalg.solve(A, (w / var) * (J.T @ y))
    cov = np.linalg.inv(A)
    changed = False
    d = np.array([b_est[0] - X[_BM, s], b_est[1] - X[_BM + 1, s], b_est[2] - X[_BM + 2, s]])
    max_var = max(cov[0, 0], max(cov[1, 1], cov[2, 2]))
    if math.sqrt(max_var) < pv[_PI.mag_bias_apply_sigma] and (
        X[_BM_ENG, s] > 0.5
        or (d @ (A @ d) > pv[_PI.mag_bias_apply_sigmas] ** 2 and math.sqrt(d @ d) > pv[_PI.mag_bias_min_change])
    ):
        X[_BM_ENG, s] = 1.0
        for i in range(3):
            X[_BM + i, s] = b_est[i]
        changed = True
    for i in range(3):
        X[_BM_EST + i, s] = b_est[i]
        for j in range(3):
            X[_BM_A + 3 * i + j, s] = A[i, j]
    return changed


@nb.njit(inline="always", **_JIT)
def _valid3(x, y, z, full_range, min_norm):
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        return False
    lim = 0.99 * full_range
    if abs(x) >= lim or abs(y) >= lim or abs(z) >= lim:
        return False
    return math.sqrt(x * x + y * y + z * z) >= min_norm


@nb.njit(**_JIT)
def _run_block(X, t_prev, gyr, acc, mag, t_ns, has_time, pv, out_q, out_P, out_b, out_flags):
    """Run EKF#2 over a block: X [N_ROWS, S] (in/out), t_prev [S] int64 (in/out), gyr/acc/mag [T, 3, S],
    t_ns [T, S] int64 (ignored unless has_time), pv params vector; outputs [T, 4|9|3, S] and [T, S]."""
    T = gyr.shape[0]
    S = gyr.shape[2]
    gyr_range = pv[_PI.gyr_range]
    acc_range = pv[_PI.acc_range]
    mag_range = pv[_PI.mag_range]
    acc_min_norm = pv[_PI.acc_min_norm]
    mag_min_norm = pv[_PI.mag_min_norm]
    gap_factor = pv[_PI.gap_factor]
    rate_tol = pv[_PI.rate_tolerance]
    gap_sigma = pv[_PI.gap_rate_sigma]
    gyro_noise = pv[_PI.gyro_noise]
    acc_noise = pv[_PI.acc_noise]
    mag_noise = pv[_PI.mag_noise]
    gravity_tau = pv[_PI.gravity_tau]
    conv_sigma = pv[_PI.converge_sigma]
    conv_s = pv[_PI.converge_s]
    conv_max_s = pv[_PI.converge_max_s]
    conv_floor2 = pv[_PI.converge_floor] ** 2
    mag_init_s = pv[_PI.mag_init_s]
    rate_average = pv[_PI.rate_average] > 0.5
    q_variance = pv[_PI.q_variance]
    q_scale = pv[_PI.q_scale]
    q_threshold = pv[_PI.q_threshold]
    acc_variance = pv[_PI.acc_variance]
    acc_pre_tau = pv[_PI.acc_prefilter_tau]
    acc_scale = pv[_PI.acc_scale]
    acc_threshold = pv[_PI.acc_threshold]
    acc_thr_sig = pv[_PI.acc_threshold_sigmas]
    acc_norm_scale = pv[_PI.acc_norm_scale]
    acc_norm_thr = pv[_PI.acc_norm_threshold]
    mag_variance = pv[_PI.mag_variance]
    mag_heading_only = pv[_PI.mag_heading_only] > 0.5
    mag_delay = pv[_PI.mag_delay]
    mag_absent_s = pv[_PI.mag_absent_s]
    ekf1 = pv[_PI.ekf1_mode] > 0.5
    mag_mu = pv[_PI.mag_mu]
    mag_innov_scale = pv[_PI.mag_innov_scale]
    mag_innov_thr = pv[_PI.mag_innov_threshold]
    mag_incl_scale = pv[_PI.mag_incl_scale]
    mag_incl_thr = pv[_PI.mag_incl_threshold]
    mag_fast_tau = pv[_PI.mag_fast_tau]
    mag_slow_tau = pv[_PI.mag_slow_tau]
    norm_gate = pv[_PI.mag_norm_gate]
    dip_gate = pv[_PI.mag_dip_gate]
    ref_tau = pv[_PI.mag_ref_tau]
    max_reject = pv[_PI.mag_max_reject_s]
    new_field_s = pv[_PI.mag_new_field_s]
    qs_tau = pv[_PI.qs_tau]
    qs_gyr_dev = pv[_PI.qs_gyr_dev]
    qs_acc_dev = pv[_PI.qs_acc_dev]
    qs_rate = pv[_PI.qs_rate]
    qs_min_s = pv[_PI.qs_min_s]
    vec_tau = pv[_PI.bias_vec_tau]
    bias_update_s = pv[_PI.bias_update_s]
    bias_rw = pv[_PI.bias_random_walk]
    angle_sigma = pv[_PI.qs_angle_sigma]
    norm_tol = pv[_PI.bias_mag_norm_tol]
    acc_calib = pv[_PI.acc_calib] > 0.5
    acc_cal_int = pv[_PI.acc_calib_interval_s]
    mag_calib = pv[_PI.mag_calib] > 0.5
    mb_angle = pv[_PI.mag_bias_angle]
    mb_max_s = pv[_PI.mag_bias_max_s]

    for t in range(T):
        for s in range(S):
            flags = 0
            dt_nom = X[_DT_NOM, s]
            # ---- 1. time
            dt = dt_nom
            if has_time:
                if X[_HAS_T, s] > 0.5:
                    dt = (t_ns[t, s] - t_prev[s]) * 1e-9
                    if dt <= 0.0:
                        for i in range(4):
                            out_q[t, i, s] = X[_Q + i, s]
                        for i in range(9):
                            out_P[t, i, s] = X[_P + i, s]
                        for i in range(3):
                            out_b[t, i, s] = X[_BG + i, s]
                        out_flags[t, s] = _F_BACK
                        continue
                t_prev[s] = t_ns[t, s]
                X[_HAS_T, s] = 1.0
            gap = dt > gap_factor * dt_nom
            if gap:
                flags |= _F_GAP
            elif abs(dt / dt_nom - 1.0) > rate_tol:
                flags |= _F_RATE
            # ---- 1. input checks
            gx, gy, gz = gyr[t, 0, s], gyr[t, 1, s], gyr[t, 2, s]
            ax, ay, az = acc[t, 0, s], acc[t, 1, s], acc[t, 2, s]
            mx, my, mz = mag[t, 0, s], mag[t, 1, s], mag[t, 2, s]
            gyr_ok = _valid3(gx, gy, gz, gyr_range, 0.0)
            acc_ok = _valid3(ax, ay, az, acc_range, acc_min_norm)
            mag_ok = _valid3(mx, my, mz, mag_range, mag_min_norm)
            X[_MAG_ABS, s] = 0.0 if mag_ok else X[_MAG_ABS, s] + dt
            long_absent = X[_MAG_ABS, s] > mag_absent_s
            has_prev = X[_HAS_GPREV, s] > 0.5
            extra_q = 0.0
            if not gyr_ok:
                flags |= _F_GYR_INV
                if has_prev:
                    gx, gy, gz = X[_GPREV, s], X[_GPREV + 1, s], X[_GPREV + 2, s]
                else:
                    gx, gy, gz = 0.0, 0.0, 0.0
                extra_q += (gap_sigma * dt) ** 2
            if has_prev:
                px_, py_, pz_ = X[_GPREV, s], X[_GPREV + 1, s], X[_GPREV + 2, s]
            else:
                px_, py_, pz_ = gx, gy, gz
            if gap:
                extra_q += (gap_sigma * (dt - dt_nom)) ** 2
                X[_QS_ON, s] = 0.0
                X[_QS_ST, s] = 0.0
                X[_QS_GD, s] = 1.0
                X[_QS_AD, s] = 1.0
                X[_BG_ACT, s] = 0.0
                X[_BM_HAS, s] = 0.0
                X[_MR_SOK, s] = 0.0
                X[_ALP_OK, s] = 0.0
            # ---- 2. quasi-static detector
            bgx, bgy, bgz = X[_BG, s], X[_BG + 1, s], X[_BG + 2, s]
            quasi_static = False
            if gyr_ok and acc_ok:
                if X[_QS_ON, s] < 0.5:
                    X[_QS_GM, s], X[_QS_GM + 1, s], X[_QS_GM + 2, s] = gx, gy, gz
                    X[_QS_AM, s], X[_QS_AM + 1, s], X[_QS_AM + 2, s] = ax, ay, az
                    X[_QS_GD, s] = 4.0 * qs_gyr_dev**2
                    X[_QS_AD, s] = 4.0 * qs_acc_dev**2
                    X[_QS_ON, s] = 1.0
                al = 1.0 - math.exp(-dt / qs_tau)
                m0 = X[_QS_GM, s] + al * (gx - X[_QS_GM, s])
                m1 = X[_QS_GM + 1, s] + al * (gy - X[_QS_GM + 1, s])
                m2 = X[_QS_GM + 2, s] + al * (gz - X[_QS_GM + 2, s])
                X[_QS_GM, s], X[_QS_GM + 1, s], X[_QS_GM + 2, s] = m0, m1, m2
                n0 = X[_QS_AM, s] + al * (ax - X[_QS_AM, s])
                n1 = X[_QS_AM + 1, s] + al * (ay - X[_QS_AM + 1, s])
                n2 = X[_QS_AM + 2, s] + al * (az - X[_QS_AM + 2, s])
                X[_QS_AM, s], X[_QS_AM + 1, s], X[_QS_AM + 2, s] = n0, n1, n2
                dg = (gx - m0) ** 2 + (gy - m1) ** 2 + (gz - m2) ** 2
                da = (ax - n0) ** 2 + (ay - n1) ** 2 + (az - n2) ** 2
                X[_QS_GD, s] += al * (dg - X[_QS_GD, s])
                X[_QS_AD, s] += al * (da - X[_QS_AD, s])
                rate = math.sqrt((m0 - bgx) ** 2 + (m1 - bgy) ** 2 + (m2 - bgz) ** 2)
                steady = X[_QS_GD, s] < qs_gyr_dev**2 and X[_QS_AD, s] < qs_acc_dev**2 and rate < qs_rate
                X[_QS_ST, s] = X[_QS_ST, s] + dt if steady else 0.0
                quasi_static = X[_QS_ST, s] >= qs_min_s
            else:
                X[_QS_ON, s] = 0.0
                X[_QS_ST, s] = 0.0
                X[_QS_GD, s] = 1.0
                X[_QS_AD, s] = 1.0
            if quasi_static:
                flags |= _F_QS
                # gravity magnitude as this accelerometer reads it (thesis' g_avg)
                gn = math.sqrt(
                    (X[_QS_AM, s] - X[_BA, s]) ** 2
                    + (X[_QS_AM + 1, s] - X[_BA + 1, s]) ** 2
                    + (X[_QS_AM + 2, s] - X[_BA + 2, s]) ** 2
                )
                X[_GREF, s] += (1.0 - math.exp(-dt / gravity_tau)) * (gn - X[_GREF, s])
            gravity = X[_GREF, s]
            # ---- 2. gyro bias (eq. 4.5–4.7)
            rw = bias_rw * bias_rw * dt
            X[_BG_P, s] += rw
            X[_BG_P + 4, s] += rw
            X[_BG_P + 8, s] += rw
            if not acc_ok:
                X[_BG_ACT, s] = 0.0
            else:
                alv = 1.0 - math.exp(-dt / vec_tau)
                an = math.sqrt(ax * ax + ay * ay + az * az)
                ux, uy, uz = ax / an, ay / an, az / an
                if X[_BG_LPON, s] < 0.5:
                    X[_BG_GLP, s], X[_BG_GLP + 1, s], X[_BG_GLP + 2, s] = ux, uy, uz
                    X[_BG_LPON, s] = 1.0
                    X[_BG_MOK, s] = 1.0 if mag_ok else 0.0
                    if mag_ok:
                        mn = math.sqrt(mx * mx + my * my + mz * mz)
                        X[_BG_MN, s] = mn
                        X[_BG_MLP, s], X[_BG_MLP + 1, s], X[_BG_MLP + 2, s] = mx / mn, my / mn, mz / mn
                else:
                    v0 = X[_BG_GLP, s] + alv * (ux - X[_BG_GLP, s])
                    v1 = X[_BG_GLP + 1, s] + alv * (uy - X[_BG_GLP + 1, s])
                    v2 = X[_BG_GLP + 2, s] + alv * (uz - X[_BG_GLP + 2, s])
                    vn = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
                    X[_BG_GLP, s], X[_BG_GLP + 1, s], X[_BG_GLP + 2, s] = v0 / vn, v1 / vn, v2 / vn
                    if not mag_ok:
                        if long_absent:
                            X[_BG_MOK, s] = 0.0
                    elif X[_BG_MOK, s] < 0.5:
                        mn = math.sqrt(mx * mx + my * my + mz * mz)
                        X[_BG_MN, s] = mn
                        X[_BG_MLP, s], X[_BG_MLP + 1, s], X[_BG_MLP + 2, s] = mx / mn, my / mn, mz / mn
                        X[_BG_MOK, s] = 1.0
                    else:
                        mn = math.sqrt(mx * mx + my * my + mz * mz)
                        X[_BG_MN, s] += alv * (mn - X[_BG_MN, s])
                        v0 = X[_BG_MLP, s] + alv * (mx / mn - X[_BG_MLP, s])
                        v1 = X[_BG_MLP + 1, s] + alv * (my / mn - X[_BG_MLP + 1, s])
                        v2 = X[_BG_MLP + 2, s] + alv * (mz / mn - X[_BG_MLP + 2, s])
                        vn = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
                        X[_BG_MLP, s], X[_BG_MLP + 1, s], X[_BG_MLP + 2, s] = v0 / vn, v1 / vn, v2 / vn
                if not quasi_static:
                    X[_BG_ACT, s] = 0.0
                elif X[_BG_ACT, s] < 0.5:
                    X[_BG_ACT, s] = 1.0
                    X[_BG_T, s] = 0.0
                    X[_BG_SINCE, s] = 0.0
                    for i in range(3):
                        X[_BG_INT + i, s] = 0.0
                        X[_BG_B0 + i, s] = X[_BG + i, s]
                        X[_BG_G0 + i, s] = X[_BG_GLP + i, s]
                        X[_BG_M0 + i, s] = X[_BG_MLP + i, s]
                    for i in range(9):
                        X[_BG_P0 + i, s] = X[_BG_P + i, s]
                    X[_BG_MN0, s] = X[_BG_MN, s] if X[_BG_MOK, s] > 0.5 else 0.0
                else:
                    X[_BG_T, s] += dt
                    X[_BG_SINCE, s] += dt
                    X[_BG_INT, s] += gx * dt
                    X[_BG_INT + 1, s] += gy * dt
                    X[_BG_INT + 2, s] += gz * dt
                    if X[_BG_SINCE, s] >= bias_update_s:
                        X[_BG_SINCE, s] = 0.0
                        _solve_interval(
                            X, s, X[_BG_T, s], gyro_noise, acc_noise, gravity, vec_tau, mag_noise, norm_tol, angle_sigma
                        )
            # ---- magnetometer latency: turn the field forward by the rotation over the delay
            if mag_ok and mag_delay > 0.0:
                lw, lx, ly, lz = _expmap(
                    (gx - X[_BG, s]) * mag_delay, (gy - X[_BG + 1, s]) * mag_delay, (gz - X[_BG + 2, s]) * mag_delay
                )
                mx, my, mz = _rotate(lw, -lx, -ly, -lz, mx, my, mz)
            # ---- 3. prediction (eq. 4.8–4.10)
            if rate_average:
                wx, wy, wz = 0.5 * (gx + px_), 0.5 * (gy + py_), 0.5 * (gz + pz_)
            else:
                wx, wy, wz = gx, gy, gz
            ox, oy, oz = wx - X[_BG, s], wy - X[_BG + 1, s], wz - X[_BG + 2, s]
            omega_norm = math.sqrt(ox * ox + oy * oy + oz * oz)
            dw, dx, dy, dz = _expmap(ox * dt, oy * dt, oz * dt)
            qw, qx, qy, qz = _qmul(X[_Q, s], X[_Q + 1, s], X[_Q + 2, s], X[_Q + 3, s], dw, dx, dy, dz)
            qw, qx, qy, qz = _normalize4(qw, qx, qy, qz)
            qvar = dt * (q_variance + q_scale * max(omega_norm - q_threshold, 0.0)) + extra_q
            p00 = X[_P, s] + qvar
            p01 = X[_P + 1, s]
            p02 = X[_P + 2, s]
            p11 = X[_P + 4, s] + qvar
            p12 = X[_P + 5, s]
            p22 = X[_P + 8, s] + qvar
            converged = X[_CONV, s] > 0.5
            has_za, has_zm = False, False  # residuals seen while converging
            cza0, cza1, czm = 0.0, 0.0, 0.0
            if not converged:  # high gain while converging: the prediction is not trusted
                p00, p11, p22 = max(p00, conv_floor2), max(p11, conv_floor2), max(p22, conv_floor2)
            if gyr_ok:
                X[_GPREV, s], X[_GPREV + 1, s], X[_GPREV + 2, s] = gx, gy, gz
                X[_HAS_GPREV, s] = 1.0
            # predicted up in the sensor frame (eq. 4.11)
            upx, upy, upz = _rotate(qw, -qx, -qy, -qz, 0.0, 0.0, 1.0)
            tilt_var = max(p00, p11)
            # ---- 4. accelerometer: joint update, first block (tilt, H = [I2 0])
            d0, d1, d2 = 0.0, 0.0, 0.0
            # posterior covariance after acc (starts as prior)
            a00, a01, a02, a11, a12, a22 = p00, p01, p02, p11, p12, p22
            acc_disturbed = False
            aux, auy, auz = 0.0, 0.0, 0.0
            if acc_ok:
                cax, cay, caz = ax - X[_BA, s], ay - X[_BA + 1, s], az - X[_BA + 2, s]
                a_norm = math.sqrt(cax * cax + cay * cay + caz * caz)
                aux, auy, auz = cax / a_norm, cay / a_norm, caz / a_norm
                # gyro-carried low-pass of the specific force (carry by q_Δ, blend in the sample)
                if X[_ALP_OK, s] < 0.5:
                    X[_ALP, s], X[_ALP + 1, s], X[_ALP + 2, s] = cax, cay, caz
                    X[_ALP_OK, s] = 1.0
                lpx, lpy, lpz = _rotate(dw, -dx, -dy, -dz, X[_ALP, s], X[_ALP + 1, s], X[_ALP + 2, s])
                al_pre = 1.0 - math.exp(-dt / acc_pre_tau) if acc_pre_tau > 0.0 else 1.0
                # eq. 4.13 evidence: innovation of the raw sample, low-passed like the measurement
                wax, way, waz = _rotate(qw, qx, qy, qz, cax, cay, caz)
                e_a = math.sqrt(way * way + wax * wax) / gravity
                X[_AE, s] += al_pre * (e_a - X[_AE, s])
                if converged:
                    thr = acc_threshold + acc_thr_sig * math.sqrt(tilt_var)
                    dens = acc_variance + acc_scale * max(X[_AE, s] - thr, 0.0)
                else:
                    dens = acc_variance
                lpx, lpy, lpz = lpx + al_pre * (cax - lpx), lpy + al_pre * (cay - lpy), lpz + al_pre * (caz - lpz)
                X[_ALP, s], X[_ALP + 1, s], X[_ALP + 2, s] = lpx, lpy, lpz
                if converged and not ekf1:  # linear residual of the low-passed specific force
                    wax, way, waz = _rotate(qw, qx, qy, qz, lpx, lpy, lpz)
                    zx, zy = way / gravity, -wax / gravity
                else:  # eq. 4.12, exact-angle residual of the unit reading
                    wax, way, waz = _rotate(qw, qx, qy, qz, aux, auy, auz)
                    zx, zy = way, -wax
                    sn = math.sqrt(zx * zx + zy * zy)
                    ang = math.atan2(sn, waz)
                    kk = ang / max(sn, 1e-12) if sn > 1e-12 else 1.0
                    zx *= kk
                    zy *= kk
                    has_za, cza0, cza1 = True, zx, zy
                    dens = acc_variance + acc_norm_scale * max(abs(a_norm - gravity) - acc_norm_thr, 0.0)
                acc_disturbed = dens > acc_variance
                r = dens / dt
                s00 = p00 + r
                s01 = p01
                s11 = p11 + r
                det = s00 * s11 - s01 * s01
                i00, i01, i11 = s11 / det, -s01 / det, s00 / det
                # K = P[:, :2] S⁻¹ (rows 0..2)
                k00 = p00 * i00 + p01 * i01
                k01 = p00 * i01 + p01 * i11
                k10 = p01 * i00 + p11 * i01
                k11 = p01 * i01 + p11 * i11
                k20 = p02 * i00 + p12 * i01
                k21 = p02 * i01 + p12 * i11
                d0 = k00 * zx + k01 * zy
                d1 = k10 * zx + k11 * zy
                d2 = k20 * zx + k21 * zy
                # (I − K H) P, H = [I2 0]; symmetrised
                a00 = p00 - (k00 * p00 + k01 * p01)
                a01 = p01 - (k00 * p01 + k01 * p11)
                a10 = p01 - (k10 * p00 + k11 * p01)
                a02 = p02 - (k00 * p02 + k01 * p12)
                a20 = p02 - (k20 * p00 + k21 * p01)
                a11 = p11 - (k10 * p01 + k11 * p11)
                a12 = p12 - (k10 * p02 + k11 * p12)
                a21 = p12 - (k20 * p01 + k21 * p11)
                a22 = p22 - (k20 * p02 + k21 * p12)
                a01 = 0.5 * (a01 + a10)
                a02 = 0.5 * (a02 + a20)
                a12 = 0.5 * (a12 + a21)
            else:
                flags |= _F_ACC_INV
                if X[_ALP_OK, s] > 0.5:
                    lpx, lpy, lpz = _rotate(dw, -dx, -dy, -dz, X[_ALP, s], X[_ALP + 1, s], X[_ALP + 2, s])
                    X[_ALP, s], X[_ALP + 1, s], X[_ALP + 2, s] = lpx, lpy, lpz
            if acc_disturbed:
                flags |= _F_ACC_D
            # ---- 5. magnetometer
            heading_from_mag = False
            m_use = False
            cmx, cmy, cmz = 0.0, 0.0, 0.0
            if mag_ok:
                cmx, cmy, cmz = mx - X[_BM, s], my - X[_BM + 1, s], mz - X[_BM + 2, s]
                m_use = math.sqrt(cmx * cmx + cmy * cmy + cmz * cmz) >= mag_min_norm
            if m_use and ekf1:
                # EKF#1: full 3-D update against the reference reset from the previous field (thesis)
                X[_MAG_SEEN, s] = 1.0
                n = math.sqrt(cmx * cmx + cmy * cmy + cmz * cmz)
                mux, muy, muz = cmx / n, cmy / n, cmz / n
                if X[_MR_SOK, s] < 0.5:
                    X[_MR_MF, s], X[_MR_MF + 1, s], X[_MR_MF + 2, s] = mux, muy, muz
                    X[_MR_SOK, s] = 1.0
                vx, vy, vz = _rotate(qw, qx, qy, qz, X[_MR_MF, s], X[_MR_MF + 1, s], X[_MR_MF + 2, s])
                rx, ry, rz = 0.0, math.sqrt(vx * vx + vy * vy), vz
                uxw, uyw, uzw = _rotate(qw, qx, qy, qz, mux, muy, muz)
                has_zm, czm = True, math.atan2(uxw, uyw)
                rm = mag_variance / dt
                for row in range(3):
                    if row == 0:
                        h0, h1, h2_, yv = 0.0, -rz, ry, uxw - rx
                    elif row == 1:
                        h0, h1, h2_, yv = rz, 0.0, -rx, uyw - ry
                    else:
                        h0, h1, h2_, yv = -ry, rx, 0.0, uzw - rz
                    innov = yv - (h0 * d0 + h1 * d1 + h2_ * d2)
                    ph0 = a00 * h0 + a01 * h1 + a02 * h2_
                    ph1 = a01 * h0 + a11 * h1 + a12 * h2_
                    ph2 = a02 * h0 + a12 * h1 + a22 * h2_
                    sm = h0 * ph0 + h1 * ph1 + h2_ * ph2 + rm
                    km0, km1, km2 = ph0 / sm, ph1 / sm, ph2 / sm
                    d0 += km0 * innov
                    d1 += km1 * innov
                    d2 += km2 * innov
                    b00 = a00 - km0 * ph0
                    b11 = a11 - km1 * ph1
                    b22 = a22 - km2 * ph2
                    b01 = 0.5 * ((a01 - km0 * ph1) + (a01 - km1 * ph0))
                    b02 = 0.5 * ((a02 - km0 * ph2) + (a02 - km2 * ph0))
                    b12 = 0.5 * ((a12 - km1 * ph2) + (a12 - km2 * ph1))
                    a00, a01, a02, a11, a12, a22 = b00, b01, b02, b11, b12, b22
                X[_MR_MF, s], X[_MR_MF + 1, s], X[_MR_MF + 2, s] = mux, muy, muz
                heading_from_mag = True
            elif m_use:
                X[_MAG_SEEN, s] = 1.0
                n = math.sqrt(cmx * cmx + cmy * cmy + cmz * cmz)
                mux, muy, muz = cmx / n, cmy / n, cmz / n
                if X[_MR_SOK, s] < 0.5:
                    X[_MR_MF, s], X[_MR_MF + 1, s], X[_MR_MF + 2, s] = mux, muy, muz
                    X[_MR_MS, s], X[_MR_MS + 1, s], X[_MR_MS + 2, s] = mux, muy, muz
                    X[_MR_NF, s] = n
                    X[_MR_IS, s] = _angle_vec(upx, upy, upz, mux, muy, muz)
                    X[_MR_SOK, s] = 1.0
                a_fast = 1.0 - math.exp(-dt / mag_fast_tau)
                a_slow = 1.0 - math.exp(-dt / mag_slow_tau)
                # fast: carry by eq. 4.19 then blend the sample
                fx, fy, fz = _rotate(dw, -dx, -dy, -dz, X[_MR_MF, s], X[_MR_MF + 1, s], X[_MR_MF + 2, s])
                fx, fy, fz = fx + a_fast * (mux - fx), fy + a_fast * (muy - fy), fz + a_fast * (muz - fz)
                fn = math.sqrt(fx * fx + fy * fy + fz * fz)
                fx, fy, fz = fx / fn, fy / fn, fz / fn
                X[_MR_MF, s], X[_MR_MF + 1, s], X[_MR_MF + 2, s] = fx, fy, fz
                # slow: prediction of the previous field (eq. 4.19) and its residual
                sx, sy, sz = _rotate(dw, -dx, -dy, -dz, X[_MR_MS, s], X[_MR_MS + 1, s], X[_MR_MS + 2, s])
                sn_ = math.sqrt(sx * sx + sy * sy + sz * sz)
                residual = _angle_vec(fx, fy, fz, sx / sn_, sy / sn_, sz / sn_)
                sx, sy, sz = sx + a_slow * (fx - sx), sy + a_slow * (fy - sy), sz + a_slow * (fz - sz)
                sn_ = math.sqrt(sx * sx + sy * sy + sz * sz)
                X[_MR_MS, s], X[_MR_MS + 1, s], X[_MR_MS + 2, s] = sx / sn_, sy / sn_, sz / sn_
                X[_MR_NF, s] += a_fast * (n - X[_MR_NF, s])
                incl = _angle_vec(upx, upy, upz, fx, fy, fz)
                incl_change = abs(incl - X[_MR_IS, s])
                X[_MR_IS, s] += a_slow * (incl - X[_MR_IS, s])
                dip = 0.5 * math.pi - incl
                use = True
                ref_reset = False
                if X[_MR_READY, s] < 0.5:
                    if acc_ok:
                        dotp = aux * mux + auy * muy + auz * muz
                    else:
                        dotp = upx * mux + upy * muy + upz * muz
                    X[_MR_INS, s] += n
                    X[_MR_IDS, s] += math.asin(min(max(dotp, -1.0), 1.0))
                    X[_MR_IC, s] += 1.0
                    X[_MR_IT, s] += dt
                    if X[_MR_IT, s] >= mag_init_s:
                        X[_MR_NREF, s] = X[_MR_INS, s] / X[_MR_IC, s]
                        X[_MR_DREF, s] = X[_MR_IDS, s] / X[_MR_IC, s]
                        X[_MR_READY, s] = 1.0
                    mdens = mag_variance
                else:
                    if omega_norm <= mag_mu:
                        mdens = mag_variance + mag_innov_scale * max(residual - mag_innov_thr, 0.0)
                    else:
                        mdens = mag_variance + mag_incl_scale * max(incl_change - mag_incl_thr, 0.0)
                    gated = abs(X[_MR_NF, s] / X[_MR_NREF, s] - 1.0) > norm_gate or abs(dip - X[_MR_DREF, s]) > dip_gate
                    if not gated:
                        X[_MR_REJ, s] = 0.0
                        X[_MR_CT, s] = 0.0
                        if mdens <= 2.0 * mag_variance:
                            a_ref = 1.0 - math.exp(-dt / ref_tau)
                            X[_MR_NREF, s] += a_ref * (X[_MR_NF, s] - X[_MR_NREF, s])
                            X[_MR_DREF, s] += a_ref * (dip - X[_MR_DREF, s])
                        if mdens > 2.0 * mag_variance:
                            flags |= _F_MAG_D
                    else:
                        flags |= _F_MAG_D
                        X[_MR_REJ, s] += dt
                        stable = (
                            X[_MR_CT, s] > 0.0
                            and abs(X[_MR_NF, s] / X[_MR_CN, s] - 1.0) < 0.5 * norm_gate
                            and abs(dip - X[_MR_CD, s]) < 0.5 * dip_gate
                            and residual < mag_innov_thr
                        )
                        if stable:
                            X[_MR_CN, s] += a_slow * (X[_MR_NF, s] - X[_MR_CN, s])
                            X[_MR_CD, s] += a_slow * (dip - X[_MR_CD, s])
                            X[_MR_CT, s] += dt
                        else:
                            X[_MR_CN, s] = X[_MR_NF, s]
                            X[_MR_CD, s] = dip
                            X[_MR_CT, s] = dt
                        if X[_MR_REJ, s] >= max_reject and X[_MR_CT, s] >= new_field_s:
                            X[_MR_NREF, s] = X[_MR_CN, s]
                            X[_MR_DREF, s] = X[_MR_CD, s]
                            X[_MR_REJ, s] = 0.0
                            X[_MR_CT, s] = 0.0
                            ref_reset = True
                        else:
                            use = False
                if use:
                    uxw, uyw, uzw = _rotate(qw, qx, qy, qz, mux, muy, muz)
                    h2 = uxw * uxw + uyw * uyw
                    zm = _wrap(math.atan2(uxw, uyw) - X[_MR_PSI, s])
                    if mag_heading_only:
                        hx, hy = 0.0, 0.0
                    else:
                        hx = -uzw * uxw / h2
                        hy = -uzw * uyw / h2
                    if ref_reset:  # the smoothed field's current heading becomes the reference
                        fwx, fwy, _ = _rotate(qw, qx, qy, qz, X[_MR_MF, s], X[_MR_MF + 1, s], X[_MR_MF + 2, s])
                        X[_MR_PSI, s] = math.atan2(fwx, fwy)
                        zm = 0.0
                        flags |= _F_RESET
                    has_zm, czm = True, zm
                    if h2 > 1e-2:
                        rm = mdens / (dt * h2)
                        # sequential form: residual relative to the acc correction, on the acc posterior
                        innov = zm - (hx * d0 + hy * d1 + d2)
                        # PHᵀ with H = [hx, hy, 1]
                        ph0 = a00 * hx + a01 * hy + a02
                        ph1 = a01 * hx + a11 * hy + a12
                        ph2 = a02 * hx + a12 * hy + a22
                        sm = hx * ph0 + hy * ph1 + ph2 + rm
                        km0, km1, km2 = ph0 / sm, ph1 / sm, ph2 / sm
                        d0 += km0 * innov
                        d1 += km1 * innov
                        d2 += km2 * innov
                        # (I − K H) P_a, symmetrised
                        b00 = a00 - km0 * ph0
                        b11 = a11 - km1 * ph1
                        b22 = a22 - km2 * ph2
                        b01 = 0.5 * ((a01 - km0 * ph1) + (a01 - km1 * ph0))
                        b02 = 0.5 * ((a02 - km0 * ph2) + (a02 - km2 * ph0))
                        b12 = 0.5 * ((a12 - km1 * ph2) + (a12 - km2 * ph1))
                        a00, a01, a02, a11, a12, a22 = b00, b01, b02, b11, b12, b22
                        heading_from_mag = True
            else:
                flags |= _F_MAG_INV
                if long_absent or X[_MR_SOK, s] < 0.5:
                    X[_MR_SOK, s] = 0.0
                else:  # a short absence: carry the smoothed fields by the gyroscope (eq. 4.19)
                    for o in (_MR_MF, _MR_MS):
                        vx, vy, vz = _rotate(dw, -dx, -dy, -dz, X[o, s], X[o + 1, s], X[o + 2, s])
                        vn = math.sqrt(vx * vx + vy * vy + vz * vz)
                        X[o, s], X[o + 1, s], X[o + 2, s] = vx / vn, vy / vn, vz / vn
            if not heading_from_mag:
                flags |= _F_GYRO_ONLY
            # ---- 6. apply the fused correction and renormalise
            ew, ex, ey, ez = _expmap(d0, d1, d2)
            qw, qx, qy, qz = _qmul(ew, ex, ey, ez, qw, qx, qy, qz)
            qw, qx, qy, qz = _normalize4(qw, qx, qy, qz)
            X[_Q, s], X[_Q + 1, s], X[_Q + 2, s], X[_Q + 3, s] = qw, qx, qy, qz
            X[_P, s], X[_P + 1, s], X[_P + 2, s] = a00, a01, a02
            X[_P + 3, s], X[_P + 4, s], X[_P + 5, s] = a01, a11, a12
            X[_P + 6, s], X[_P + 7, s], X[_P + 8, s] = a02, a12, a22
            tilt_sigma = math.sqrt(max(a00, a11))
            if not converged:  # converged once the low-passed residuals are small
                a_c = 1.0 - math.exp(-dt / conv_s)
                first = X[_CONV_AGE, s] == 0.0
                if has_za:
                    if first:
                        X[_CONV_ZA, s], X[_CONV_ZA + 1, s] = cza0, cza1
                    else:
                        X[_CONV_ZA, s] += a_c * (cza0 - X[_CONV_ZA, s])
                        X[_CONV_ZA + 1, s] += a_c * (cza1 - X[_CONV_ZA + 1, s])
                if has_zm:
                    X[_CONV_ZM, s] = czm if first else X[_CONV_ZM, s] + a_c * (czm - X[_CONV_ZM, s])
                X[_CONV_AGE, s] += dt
                small = (
                    max(abs(X[_CONV_ZA, s]), abs(X[_CONV_ZA + 1, s])) < conv_sigma and abs(X[_CONV_ZM, s]) < conv_sigma
                )
                if (small and X[_CONV_AGE, s] >= 2.0 * conv_s) or X[_CONV_AGE, s] >= conv_max_s:
                    X[_CONV, s] = 1.0
            elif tilt_sigma > 3.0 * conv_sigma:  # lost (e.g. a long gap): converge again
                X[_CONV, s] = 0.0
                X[_CONV_AGE, s] = 0.0
            if X[_CONV, s] < 0.5:
                flags |= _F_CONV
            # ---- 7. online calibration (eq. 4.18)
            if acc_calib and quasi_static and not acc_disturbed:
                X[_BA_T, s] += dt
                if X[_BA_T, s] >= acc_cal_int:
                    step_time = X[_BA_T, s]
                    X[_BA_T, s] = 0.0
                    gx2, gy2, gz2 = _rotate(qw, -qx, -qy, -qz, 0.0, 0.0, 1.0)
                    _acc_calib_step(X, s, step_time, gx2, gy2, gz2, tilt_var, pv)
            else:
                X[_BA_T, s] = 0.0
            if mag_calib:
                if not mag_ok:
                    if long_absent:
                        X[_BM_HAS, s] = 0.0
                    elif X[_BM_HAS, s] > 0.5:  # keep turning the anchor until the next field sample
                        cw, cx, cy, cz = _qmul(
                            X[_BM_AQ, s], X[_BM_AQ + 1, s], X[_BM_AQ + 2, s], X[_BM_AQ + 3, s], dw, dx, dy, dz
                        )
                        cw, cx, cy, cz = _normalize4(cw, cx, cy, cz)
                        X[_BM_AQ, s], X[_BM_AQ + 1, s], X[_BM_AQ + 2, s], X[_BM_AQ + 3, s] = cw, cx, cy, cz
                        X[_BM_AT, s] += dt
                elif X[_BM_HAS, s] < 0.5:
                    X[_BM_AM, s], X[_BM_AM + 1, s], X[_BM_AM + 2, s] = mx, my, mz
                    X[_BM_AQ, s], X[_BM_AQ + 1, s], X[_BM_AQ + 2, s], X[_BM_AQ + 3, s] = 1.0, 0.0, 0.0, 0.0
                    X[_BM_AT, s] = 0.0
                    X[_BM_HAS, s] = 1.0
                else:
                    cw, cx, cy, cz = _qmul(
                        X[_BM_AQ, s], X[_BM_AQ + 1, s], X[_BM_AQ + 2, s], X[_BM_AQ + 3, s], dw, dx, dy, dz
                    )
                    cw, cx, cy, cz = _normalize4(cw, cx, cy, cz)
                    X[_BM_AQ, s], X[_BM_AQ + 1, s], X[_BM_AQ + 2, s], X[_BM_AQ + 3, s] = cw, cx, cy, cz
                    X[_BM_AT, s] += dt
                    turn = 2.0 * math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), abs(cw))
                    if turn >= mb_angle or X[_BM_AT, s] >= mb_max_s:
                        if turn >= 0.5 * mb_angle:
                            if _mag_calib_step(X, s, mx, my, mz, turn, dt, pv):
                                X[_MR_SOK, s] = 0.0
                        X[_BM_AM, s], X[_BM_AM + 1, s], X[_BM_AM + 2, s] = mx, my, mz
                        X[_BM_AQ, s], X[_BM_AQ + 1, s], X[_BM_AQ + 2, s], X[_BM_AQ + 3, s] = 1.0, 0.0, 0.0, 0.0
                        X[_BM_AT, s] = 0.0
            # ---- outputs
            out_q[t, 0, s], out_q[t, 1, s], out_q[t, 2, s], out_q[t, 3, s] = qw, qx, qy, qz
            for i in range(9):
                out_P[t, i, s] = X[_P + i, s]
            out_b[t, 0, s], out_b[t, 1, s], out_b[t, 2, s] = X[_BG, s], X[_BG + 1, s], X[_BG + 2, s]
            out_flags[t, s] = flags


def run_block(
    state: Ekf2State,
    gyr: np.ndarray,
    acc: np.ndarray,
    mag: np.ndarray,
    t_ns: np.ndarray | None = None,
    params: Ekf2Params = DEFAULT,
) -> tuple[Ekf2State, dict[str, np.ndarray]]:
    """Run EKF#2 over a block of T samples of S sensors, continuing from ``state``.

    gyr rad/s, acc m/s², mag µT: [T, S, 3], calibrated (NaN marks an absent or broken sample);
    t_ns: [T] or [T, S] int64 hub time, or None for samples exactly 1/rate apart.
    Returns (new state, outputs) with outputs ``q_world_from_sensor`` [T, S, 4], ``cov``
    [T, S, 3, 3] rad², ``gyro_bias`` [T, S, 3] rad/s, ``flags`` [T, S] uint16.
    """
    gyr = np.asarray(gyr, dtype=np.float64)
    T, S = gyr.shape[:2]
    if state.n_sensors != S:
        raise ValueError(f"fusion: state has {state.n_sensors} sensors but the data has {S}")
    g = np.ascontiguousarray(gyr.transpose(0, 2, 1))
    a = np.ascontiguousarray(np.asarray(acc, dtype=np.float64).transpose(0, 2, 1))
    m = np.ascontiguousarray(np.asarray(mag, dtype=np.float64).transpose(0, 2, 1))
    has_time = t_ns is not None
    if has_time:
        tt = np.asarray(t_ns, dtype=np.int64)
        tt = np.ascontiguousarray(np.broadcast_to(tt[:, None] if tt.ndim == 1 else tt, (T, S)))
    else:
        tt = np.zeros((1, S), dtype=np.int64)
    X = state.pack()
    t_prev = state.t_prev_ns.copy()
    out_q = np.empty((T, 4, S))
    out_P = np.empty((T, 9, S))
    out_b = np.empty((T, 3, S))
    out_flags = np.empty((T, S), dtype=np.int64)
    _run_block(X, t_prev, g, a, m, tt, has_time, params_array(params), out_q, out_P, out_b, out_flags)
    outputs = {
        "q_world_from_sensor": out_q.transpose(0, 2, 1),
        "cov": out_P.transpose(0, 2, 1).reshape(T, S, 3, 3),
        "gyro_bias": out_b.transpose(0, 2, 1),
        "flags": out_flags.astype(np.uint16),
    }
    return Ekf2State.unpack(X, t_prev), outputs
