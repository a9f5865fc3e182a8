"""EKF#2, the fast path: all sensors of a block batched in one compiled loop (numba).

The algorithm is exactly that of ekf2_reference.py (read that one to understand it); a test holds
the two equal sample by sample. What differs is only how it is computed:

- the state is packed, ``X [S, n_rows]`` (one row per sensor, state.py), and all sensors of a
  block run in one call (:func:`run_block` from an ``Ekf2State``, :func:`step_packed` on a packed
  state kept between calls);
- the accelerometer and magnetometer corrections are applied as one joint update in sequential
  form (acc, then heading on the acc-corrected covariance, both linearised at the prediction),
  which is algebraically identical to the corrected information fusion of eq. 4.22–4.23 but
  needs no 3×3 inverses;
- 3×3 algebra is written out in scalars (no allocation per sample);
- the loop in ``_run_block`` is the reference's ``step`` cut into its steps, one inlined function
  each (numba ``inline="always"``), in its order: inputs and time (``_time_step``,
  ``_gyro_input_step``, ``_field_interval_step``), the throughput window (``_window_*``), node side
  (``_quasi_static_step``, ``_gyro_bias_step``), prediction (``_strapdown``, ``_predict_step``),
  magnetometer lag (``_mag_lag_step``), accelerometer (``_acc_step``, ``_tilt_update``),
  magnetometer (``_mag_evidence_step``, ``_mag_gate_step``, ``_heading_residual_step``,
  ``_heading_update``; EKF#1: ``_field_update_3d_step``), apply (``_apply_step``,
  ``_convergence_step``) and online calibration (``_acc_calib_update``, ``_mag_calib_update``).
  Each step reads its own parameters from the params vector (positions ``_PI``) and its state from
  x, the sensor's row of X (``x[ROW.bg + 1]``: rows ``state.ROW``, one name per quantity, the names
  of state.FIELDS). The row comes as a pointer (``_ptr``), not an array, so that inlining a step
  costs no reference counting; the params vector is read into a tuple once per block (``_as_tuple``),
  whose values stay out of the loop;
- rare events (solving a quasi-static interval, a Gauss–Newton calibration step) call small
  helper functions;
- in throughput mode (correction_window.py) a sample of an open window takes a short path —
  ``_window_add`` and ``_window_output`` — and the window's last runs the correction on
  ``_window_close``'s result.

Why numba: a numpy version batched over sensors spends ~1 µs per array operation whatever S is;
the prediction and accelerometer update alone reach at most 0.4 M sensor-samples/s for 60 sensors
(measured by ``imocap bench fusion-speed``), against ~4–5 M/s here. Each sensor's step is scalar
code (not SIMD across sensors; see docs/fusion.md, "Speed"). Compiled with ``cache=True``; the
first call in a fresh environment compiles for ~46 s of CPU on the 2-core VM at low load, more
under load (bench/fusion_kernel_compile.py).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numba as nb
import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from imocap.core.fusion.flags import STATE, Flag
from imocap.core.fusion.params import DEFAULT, Ekf2Params, param_index, params_array
from imocap.core.fusion.state import N_ROWS, ROW, Ekf2State

_PI = namedtuple("ParamIndex", list(param_index()))(**param_index())  # field positions in the params vector
_N_PARAMS = len(_PI)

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
_F_STATE = int(STATE)  # what a correction says of the filter's state (repeated inside a window)

_N_AL = 8  # time constants with precomputed blend factors (see _run_block)

_JIT = {"cache": True, "nogil": True, "error_model": "numpy", "fastmath": {"arcp", "contract"}}


# --- rows without reference counts --------------------------------------------------------------
@intrinsic
def _ptr(typingctx, a, i):
    """Pointer to row i of a C-contiguous array a (element i of a 1-D one), indexed ``p[k]`` = a[i, k].

    The steps get their state row and blend factors this way, not as arrays: numba counts
    references to an array each time it is passed to an inlined function (an atomic increment and
    decrement, which also drain the store buffer), and in the branchy loop most of those pairs
    survive its pruning (~130 NRT_incref/NRT_decref calls were left in the loop, and the kernel cut
    into steps ran 17–21 % slower than the single function). Like ``X[s, k]`` it is not
    bounds-checked.
    """
    if not (isinstance(a, types.Array) and a.layout == "C"):
        return None  # C-contiguous arrays only (their rows' elements are adjacent)
    sig = types.CPointer(a.dtype)(a, i)

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        index = [args[1]] + [context.get_constant(types.intp, 0)] * (signature.args[0].ndim - 1)
        shape, strides = cgutils.unpack_tuple(builder, ary.shape), cgutils.unpack_tuple(builder, ary.strides)
        return cgutils.get_item_pointer2(context, builder, ary.data, shape, strides, "C", index)

    return sig, codegen


@intrinsic
def _as_tuple(typingctx, a, n):
    """The n (a constant) first values of a C-contiguous 1-D array as a tuple.

    _run_block reads the params vector this way once per block: as a tuple its values are constants
    of the loop (LLVM keeps them out of it, as the original's hoisted locals were), where loads from
    an array must be repeated after every store to X that might alias them.
    """
    if not (isinstance(a, types.Array) and a.ndim == 1 and a.layout == "C" and isinstance(n, types.IntegerLiteral)):
        return None
    k = n.literal_value
    sig = types.UniTuple(a.dtype, k)(a, n)

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        tup = cgutils.get_null_value(context.get_value_type(signature.return_type))
        for j in range(k):
            value = builder.load(builder.gep(ary.data, [context.get_constant(types.intp, j)]))
            tup = builder.insert_value(tup, value, j)
        return tup

    return sig, codegen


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
    """rotations.from_rotvec for one rotation vector.

    Below 0.5 rad (every step but a gap) cos(a/2) and sin(a/2)/a come from their Taylor series in
    a² (truncation < 1e-19), which is several times faster than the library calls and agrees with
    them to rounding.
    """
    a2 = x * x + y * y + z * z
    if a2 < 0.25:
        h2 = 0.25 * a2
        c = 1.0 - h2 * (0.5 - h2 * (1.0 / 24.0 - h2 * (1.0 / 720.0 - h2 * (1.0 / 40320.0 - h2 * (1.0 / 3628800.0)))))
        k = 0.5 * (1.0 - h2 * (1.0 / 6.0 - h2 * (1.0 / 120.0 - h2 * (1.0 / 5040.0 - h2 * (1.0 / 362880.0)))))
        return c, k * x, k * y, k * z
    a = math.sqrt(a2)
    h = 0.5 * a
    k = math.sin(h) / a
    return math.cos(h), k * x, k * y, k * z


@nb.njit(inline="always", **_JIT)
def _alpha(dt, dt_nom, tau, blend, i):
    """Low-pass blend factor 1 − exp(−dt/τ) of time constant i; precomputed (blend: the sensor's row of
    _blend_factors, [2·n]) for the nominal period and for twice it (a magnetometer at half the gyro rate)."""
    if dt == dt_nom:
        return blend[i]
    if dt == 2.0 * dt_nom:
        return blend[_N_AL + i]
    return 1.0 - math.exp(-dt / tau)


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
def _inv3_sym(a00, a01, a02, a11, a12, a22):
    """Inverse of a symmetric 3×3 matrix given by its upper triangle; returns the upper triangle."""
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    det = a00 * c00 + a01 * c01 + a02 * c02
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    return c00 / det, c01 / det, c02 / det, c11 / det, c12 / det, c22 / det


@nb.njit(inline="always", **_JIT)
def _sym_mul(i00, i01, i02, i11, i12, i22, x, y, z):
    """Symmetric 3×3 (upper triangle) times a vector."""
    return i00 * x + i01 * y + i02 * z, i01 * x + i11 * y + i12 * z, i02 * x + i12 * y + i22 * z


@nb.njit(**_JIT)
def _solve_interval(
    x, T, pv_gyro_noise, pv_acc_noise, pv_gravity, pv_vec_tau, pv_mag_noise, pv_norm_tol, pv_angle, sway_var
):
    """gyro_bias.interval_rate_update for sensor s (3 Gauss–Newton iterations); writes bg and bg_P.

    Scalar code (no temporary arrays): with H = [v]× T, HᵀH = T²(|v|² I − v vᵀ) and
    Hᵀ r = T (r × v).
    """
    gn2 = pv_gyro_noise**2 / T
    p00, p01, p02 = x[ROW.bg_P0] + gn2, x[ROW.bg_P0 + 1], x[ROW.bg_P0 + 2]
    p11, p12, p22 = x[ROW.bg_P0 + 4] + gn2, x[ROW.bg_P0 + 5], x[ROW.bg_P0 + 8] + gn2
    j00, j01, j02, j11, j12, j22 = _inv3_sym(p00, p01, p02, p11, p12, p22)  # prior information
    o0 = x[ROW.bg_int] / T - x[ROW.bg_b0]
    o1 = x[ROW.bg_int + 1] / T - x[ROW.bg_b0 + 1]
    o2 = x[ROW.bg_int + 2] / T - x[ROW.bg_b0 + 2]
    n_vec = 1
    if (
        x[ROW.bg_m_ok] > 0.5
        and x[ROW.bg_m_norm0] > 0.0
        and abs(x[ROW.bg_m_norm_lp] / x[ROW.bg_m_norm0] - 1.0) < pv_norm_tol
    ):
        n_vec = 2
    w0, w1, w2 = o0, o1, o2
    q00, q01, q02, q11, q12, q22 = p00, p01, p02, p11, p12, p22
    for _ in range(3):
        i00, i01, i02, i11, i12, i22 = j00, j01, j02, j11, j12, j22
        g0, g1, g2 = _sym_mul(j00, j01, j02, j11, j12, j22, o0 - w0, o1 - w1, o2 - w2)
        qw, qx, qy, qz = _expmap(w0 * T, w1 * T, w2 * T)
        for k in range(n_vec):
            if k == 0:
                a0, a1, sig = ROW.bg_g0, ROW.bg_g_lp, (pv_acc_noise / pv_gravity) / math.sqrt(2.0 * pv_vec_tau)
            else:
                a0, a1, sig = (
                    ROW.bg_m0,
                    ROW.bg_m_lp,
                    (pv_mag_noise / x[ROW.bg_m_norm0]) / math.sqrt(2.0 * pv_vec_tau),
                )
            vx, vy, vz = _rotate(qw, -qx, -qy, -qz, x[a0], x[a0 + 1], x[a0 + 2])
            w = 1.0 / (2.0 * sig * sig)
            rx, ry, rz = x[a1] - vx, x[a1 + 1] - vy, x[a1 + 2] - vz
            wt2 = w * T * T
            v2 = vx * vx + vy * vy + vz * vz
            i00 += wt2 * (v2 - vx * vx)
            i01 -= wt2 * vx * vy
            i02 -= wt2 * vx * vz
            i11 += wt2 * (v2 - vy * vy)
            i12 -= wt2 * vy * vz
            i22 += wt2 * (v2 - vz * vz)
            wt = w * T
            g0 += wt * (ry * vz - rz * vy)
            g1 += wt * (rz * vx - rx * vz)
            g2 += wt * (rx * vy - ry * vx)
        if pv_angle > 0.0:
            wp = 1.0 / ((pv_angle / T) ** 2 + sway_var)
            i00 += wp
            i11 += wp
            i22 += wp
            g0 -= wp * w0
            g1 -= wp * w1
            g2 -= wp * w2
        q00, q01, q02, q11, q12, q22 = _inv3_sym(i00, i01, i02, i11, i12, i22)
        d0, d1, d2 = _sym_mul(q00, q01, q02, q11, q12, q22, g0, g1, g2)
        w0, w1, w2 = w0 + d0, w1 + d1, w2 + d2
    x[ROW.bg] = x[ROW.bg_b0] + (o0 - w0)
    x[ROW.bg + 1] = x[ROW.bg_b0 + 1] + (o1 - w1)
    x[ROW.bg + 2] = x[ROW.bg_b0 + 2] + (o2 - w2)
    x[ROW.bg_P], x[ROW.bg_P + 1], x[ROW.bg_P + 2] = q00, q01, q02
    x[ROW.bg_P + 3], x[ROW.bg_P + 4], x[ROW.bg_P + 5] = q01, q11, q12
    x[ROW.bg_P + 6], x[ROW.bg_P + 7], x[ROW.bg_P + 8] = q02, q12, q22


@nb.njit(**_JIT)
def _acc_calib_step(x, step_time, gx, gy, gz, tilt_var, pv):
    """online_calibration.AccBiasEstimator Gauss–Newton step for sensor s (eq. 4.18)."""
    g_pred = np.array([gx, gy, gz])
    b = np.array([x[ROW.ba], x[ROW.ba + 1], x[ROW.ba + 2]])
    a_lp = np.array([x[ROW.qs_acc_mean], x[ROW.qs_acc_mean + 1], x[ROW.qs_acc_mean + 2]])
    grav = x[ROW.g_ref]
    y = (a_lp - b) - grav * g_pred
    var_along = pv[_PI.acc_noise] ** 2 / (2.0 * pv[_PI.qs_tau])
    var_across = grav**2 * (tilt_var + pv[_PI.acc_variance] / (2.0 * pv[_PI.qs_tau]))
    gg = np.outer(g_pred, g_pred)
    W = gg / var_along + pv[_PI.acc_calib_across] * (np.eye(3) - gg) / var_across
    A0 = np.eye(3) / pv[_PI.acc_bias_sigma] ** 2
    f = math.exp(-step_time / pv[_PI.acc_bias_forget_s])
    A = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            A[i, j] = x[ROW.ba_A + 3 * i + j]
    A = f * (A - A0) + A0 + W
    b = b + np.linalg.solve(A, W @ y)
    for i in range(3):
        x[ROW.ba + i] = b[i]
        for j in range(3):
            x[ROW.ba_A + 3 * i + j] = A[i, j]


@nb.njit(**_JIT)
def _mag_calib_step(x, mx, my, mz, turn, dt, pv):
    """online_calibration.MagBiasEstimator Gauss–Newton step for sensor s; True if the applied offset changed.

    Scalar code: with R = R(q_anchor_from_now) and J = Rᵀ − I, JᵀJ = 2I − R − Rᵀ and Jᵀy = R y − y.
    """
    aw, ax, ay, az = (
        x[ROW.bm_anchor_q],
        x[ROW.bm_anchor_q + 1],
        x[ROW.bm_anchor_q + 2],
        x[ROW.bm_anchor_q + 3],
    )
    r00 = 1 - 2 * (ay * ay + az * az)
    r01 = 2 * (ax * ay - aw * az)
    r02 = 2 * (ax * az + aw * ay)
    r10 = 2 * (ax * ay + aw * az)
    r11 = 1 - 2 * (ax * ax + az * az)
    r12 = 2 * (ay * az - aw * ax)
    r20 = 2 * (ax * az - aw * ay)
    r21 = 2 * (ay * az + aw * ax)
    r22 = 1 - 2 * (ax * ax + ay * ay)
    b0, b1, b2 = x[ROW.bm_est], x[ROW.bm_est + 1], x[ROW.bm_est + 2]
    c0, c1, c2 = x[ROW.bm_anchor_m] - b0, x[ROW.bm_anchor_m + 1] - b1, x[ROW.bm_anchor_m + 2] - b2
    # y = (m − b) − Rᵀ (anchor − b)
    y0 = (mx - b0) - (r00 * c0 + r10 * c1 + r20 * c2)
    y1 = (my - b1) - (r01 * c0 + r11 * c1 + r21 * c2)
    y2 = (mz - b2) - (r02 * c0 + r12 * c1 + r22 * c2)
    n2 = c0 * c0 + c1 * c1 + c2 * c2
    t_anchor = x[ROW.bm_anchor_time]
    gyro_var = pv[_PI.q_variance] * t_anchor + pv[_PI.q_scale] * turn
    var = 2.0 * pv[_PI.mag_noise] ** 2 / dt + n2 * gyro_var + pv[_PI.mag_bias_field_var]
    e = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2) / math.sqrt(var)
    k_h = pv[_PI.mag_bias_huber]
    w = 1.0 if e <= k_h else k_h / e
    a0 = 1.0 / pv[_PI.mag_bias_sigma] ** 2
    f = math.exp(-t_anchor / pv[_PI.mag_bias_forget_s])
    A00, A01, A02 = x[ROW.bm_A], x[ROW.bm_A + 1], x[ROW.bm_A + 2]
    A11, A12, A22 = x[ROW.bm_A + 4], x[ROW.bm_A + 5], x[ROW.bm_A + 8]
    if e > k_h:  # a run of outliers means the offset itself changed (magnet attached or removed)
        x[ROW.bm_outliers] += 1.0
        if x[ROW.bm_outliers] >= pv[_PI.mag_bias_reset_count]:
            A00, A01, A02, A11, A12, A22 = a0, 0.0, 0.0, a0, 0.0, a0
            w = 1.0
            x[ROW.bm_outliers] = 0.0
    else:
        x[ROW.bm_outliers] = 0.0
    wv = w / var
    A00 = f * (A00 - a0) + a0 + wv * (2.0 - 2.0 * r00)
    A11 = f * (A11 - a0) + a0 + wv * (2.0 - 2.0 * r11)
    A22 = f * (A22 - a0) + a0 + wv * (2.0 - 2.0 * r22)
    A01 = f * A01 + wv * (-r01 - r10)
    A02 = f * A02 + wv * (-r02 - r20)
    A12 = f * A12 + wv * (-r12 - r21)
    # Jᵀ y = R y − y
    jy0 = r00 * y0 + r01 * y1 + r02 * y2 - y0
    jy1 = r10 * y0 + r11 * y1 + r12 * y2 - y1
    jy2 = r20 * y0 + r21 * y1 + r22 * y2 - y2
    i00, i01, i02, i11, i12, i22 = _inv3_sym(A00, A01, A02, A11, A12, A22)
    s0, s1, s2 = _sym_mul(i00, i01, i02, i11, i12, i22, wv * jy0, wv * jy1, wv * jy2)
    b0, b1, b2 = b0 - s0, b1 - s1, b2 - s2
    changed = False
    # apply only where determined: W = (I + C²)⁻¹ with C = cov/σ_a², cov = A⁻¹
    sa2 = pv[_PI.mag_bias_apply_sigma] ** 2
    c00, c01, c02, c11, c12, c22 = i00 / sa2, i01 / sa2, i02 / sa2, i11 / sa2, i12 / sa2, i22 / sa2
    m00 = 1.0 + c00 * c00 + c01 * c01 + c02 * c02
    m01 = c00 * c01 + c01 * c11 + c02 * c12
    m02 = c00 * c02 + c01 * c12 + c02 * c22
    m11 = 1.0 + c01 * c01 + c11 * c11 + c12 * c12
    m12 = c01 * c02 + c11 * c12 + c12 * c22
    m22 = 1.0 + c02 * c02 + c12 * c12 + c22 * c22
    w00, w01, w02, w11, w12, w22 = _inv3_sym(m00, m01, m02, m11, m12, m22)
    n0, n1, n2 = _sym_mul(w00, w01, w02, w11, w12, w22, b0, b1, b2)
    d0, d1, d2 = n0 - x[ROW.bm], n1 - x[ROW.bm + 1], n2 - x[ROW.bm + 2]
    ad0, ad1, ad2 = _sym_mul(A00, A01, A02, A11, A12, A22, d0, d1, d2)
    significant = (d0 * ad0 + d1 * ad1 + d2 * ad2) > pv[_PI.mag_bias_apply_sigmas] ** 2 and math.sqrt(
        d0 * d0 + d1 * d1 + d2 * d2
    ) > pv[_PI.mag_bias_min_change]
    if x[ROW.bm_engaged] > 0.5 or significant:
        x[ROW.bm_engaged] = 1.0
        x[ROW.bm], x[ROW.bm + 1], x[ROW.bm + 2] = n0, n1, n2
        changed = True
    x[ROW.bm_est], x[ROW.bm_est + 1], x[ROW.bm_est + 2] = b0, b1, b2
    x[ROW.bm_A], x[ROW.bm_A + 1], x[ROW.bm_A + 2] = A00, A01, A02
    x[ROW.bm_A + 3], x[ROW.bm_A + 4], x[ROW.bm_A + 5] = A01, A11, A12
    x[ROW.bm_A + 6], x[ROW.bm_A + 7], x[ROW.bm_A + 8] = A02, A12, A22
    return changed


@nb.njit(inline="always", **_JIT)
def _end_bias_interval(x, guard):
    """gyro_bias.GyroBiasEstimator.end_interval: undo a re-solve less than guard s before the end."""
    if x[ROW.bg_active] > 0.5 and x[ROW.bg_since_solve] < guard:
        for i in range(3):
            x[ROW.bg + i] = x[ROW.bg_prev + i]
        for i in range(9):
            x[ROW.bg_P + i] = x[ROW.bg_P_prev + i]
    x[ROW.bg_active] = 0.0


@nb.njit(inline="always", **_JIT)
def _add_turned(x, o_sum, o_n, o_off, qw, qx, qy, qz, vx, vy, vz):
    """Add reading v less its sensor-fixed offset (rows o_off: it does not turn with the field), turned
    by q into the window's first frame, to the sum in rows o_sum; count it in row o_n."""
    tx, ty, tz = _rotate(qw, qx, qy, qz, vx - x[o_off], vy - x[o_off + 1], vz - x[o_off + 2])
    x[o_sum] += tx
    x[o_sum + 1] += ty
    x[o_sum + 2] += tz
    x[o_n] += 1.0


@nb.njit(inline="always", **_JIT)
def _mean_turned_back(x, o_sum, o_n, o_off, dw, dx, dy, dz):
    """Mean of the summed readings turned back by dq into the window's last frame, offset added (NaN: none)."""
    if x[o_n] == 0.0:
        return math.nan, math.nan, math.nan
    c = 1.0 / x[o_n]
    vx, vy, vz = _rotate(dw, -dx, -dy, -dz, c * x[o_sum], c * x[o_sum + 1], c * x[o_sum + 2])
    return vx + x[o_off], vy + x[o_off + 1], vz + x[o_off + 2]


@nb.njit(inline="always", **_JIT)
def _process_var(dt, omega_norm, pv):
    """Eq. 4.10 over dt s at |ω − b| = omega_norm rad/s (rad²)."""
    return dt * (pv[_PI.q_variance] + pv[_PI.q_scale] * max(omega_norm - pv[_PI.q_threshold], 0.0))


@nb.njit(inline="always", **_JIT)
def _window_add(x, dt, gx, gy, gz, wx, wy, wz, ax, ay, az, acc_ok, mx, my, mz, mag_ok, qvar_extra, pv):
    """Strapdown step of one sample into sensor s's open window: raw rate g and integrated rate w
    (rad/s), acc m/s², field µT (used where *_ok)."""
    ox, oy, oz = wx - x[ROW.bg], wy - x[ROW.bg + 1], wz - x[ROW.bg + 2]
    on = math.sqrt(ox * ox + oy * oy + oz * oz)
    dw, dx, dy, dz = _expmap(ox * dt, oy * dt, oz * dt)
    cw, cx, cy, cz = _qmul(x[ROW.win_dq], x[ROW.win_dq + 1], x[ROW.win_dq + 2], x[ROW.win_dq + 3], dw, dx, dy, dz)
    x[ROW.win_dq], x[ROW.win_dq + 1], x[ROW.win_dq + 2], x[ROW.win_dq + 3] = cw, cx, cy, cz
    x[ROW.win_g_int] += gx * dt
    x[ROW.win_g_int + 1] += gy * dt
    x[ROW.win_g_int + 2] += gz * dt
    x[ROW.win_w_int] += on * dt
    x[ROW.win_qvar] += _process_var(dt, on, pv) + qvar_extra
    if acc_ok:
        _add_turned(x, ROW.win_acc, ROW.win_acc_n, ROW.ba, cw, cx, cy, cz, ax, ay, az)
    if mag_ok:
        _add_turned(x, ROW.win_mag, ROW.win_mag_n, ROW.bm, cw, cx, cy, cz, mx, my, mz)
    x[ROW.win_n] += 1.0
    x[ROW.win_dt] += dt


@nb.njit(inline="always", **_JIT)
def _window_output(x, t, s, out_q, out_P, out_b):
    """Outputs of a sample inside a window: the last correction carried by the window's rotation."""
    qw, qx, qy, qz = _qmul(
        x[ROW.q], x[ROW.q + 1], x[ROW.q + 2], x[ROW.q + 3],
        x[ROW.win_dq], x[ROW.win_dq + 1], x[ROW.win_dq + 2], x[ROW.win_dq + 3],
    )  # fmt: skip
    out_q[t, s, 0], out_q[t, s, 1], out_q[t, s, 2], out_q[t, s, 3] = qw, qx, qy, qz  # unit to ~k·1e-16
    for i in range(9):
        out_P[t, s, i] = x[ROW.P + i]
    for i in (0, 4, 8):
        out_P[t, s, i] += x[ROW.win_qvar]
    out_b[t, s, 0], out_b[t, s, 1], out_b[t, s, 2] = x[ROW.bg], x[ROW.bg + 1], x[ROW.bg + 2]


@nb.njit(inline="always", **_JIT)
def _window_close(x, dt_c):
    """The window as one sample for the correction, and a new window. Returns (dt, mean raw rate [3],
    acc [3] or NaN, field [3] or NaN in the window's last frame with their offsets added back, rotation
    over it [4], mean |ω − b|, process variance); dt snaps to the nominal period dt_c within 1e-6."""
    n_dt = x[ROW.win_dt]
    dt = dt_c if abs(n_dt / dt_c - 1.0) < 1e-6 else n_dt
    dw, dx, dy, dz = _normalize4(x[ROW.win_dq], x[ROW.win_dq + 1], x[ROW.win_dq + 2], x[ROW.win_dq + 3])
    gx, gy, gz = x[ROW.win_g_int] / n_dt, x[ROW.win_g_int + 1] / n_dt, x[ROW.win_g_int + 2] / n_dt
    ax, ay, az = _mean_turned_back(x, ROW.win_acc, ROW.win_acc_n, ROW.ba, dw, dx, dy, dz)
    mx, my, mz = _mean_turned_back(x, ROW.win_mag, ROW.win_mag_n, ROW.bm, dw, dx, dy, dz)
    omega_norm = x[ROW.win_w_int] / n_dt
    qvar = x[ROW.win_qvar]
    x[ROW.win_dq], x[ROW.win_dq + 1], x[ROW.win_dq + 2], x[ROW.win_dq + 3] = 1.0, 0.0, 0.0, 0.0
    for i in range(3):
        x[ROW.win_g_int + i] = 0.0
        x[ROW.win_acc + i] = 0.0
        x[ROW.win_mag + i] = 0.0
    x[ROW.win_n] = x[ROW.win_dt] = x[ROW.win_w_int] = x[ROW.win_qvar] = x[ROW.win_acc_n] = x[ROW.win_mag_n] = 0.0
    return dt, gx, gy, gz, ax, ay, az, mx, my, mz, dw, dx, dy, dz, omega_norm, qvar


@nb.njit(inline="always", **_JIT)
def _valid3(x, y, z, full_range, min_norm):
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        return False
    lim = 0.99 * full_range
    if abs(x) >= lim or abs(y) >= lim or abs(z) >= lim:
        return False
    return x * x + y * y + z * z >= min_norm * min_norm


# --- the steps of one sample (ekf2_reference.Ekf2Reference.step, in its order) -----------------
# Each step reads its own parameters from the params vector pv (positions _PI) and the state of
# its sensor from that sensor's row x of X (x[ROW.name]); numba inlines them into _run_block's loop.


@nb.njit(inline="always", **_JIT)
def _output_state(x, t, s, out_q, out_P, out_b):
    """Sample t's outputs of sensor s from its state row x: orientation, covariance, gyro bias."""
    for i in range(4):
        out_q[t, s, i] = x[ROW.q + i]
    for i in range(9):
        out_P[t, s, i] = x[ROW.P + i]
    for i in range(3):
        out_b[t, s, i] = x[ROW.bg + i]


@nb.njit(inline="always", **_JIT)
def _time_step(x, t_now, t_last, has_time, pv):
    """1. time: the step dt (s) to this sample (hub time t_now ns; t_last points to the sensor's
    previous one, updated), whether it is a gap, and its time flags.

    Returns (dt, gap, flags); dt ≤ 0 with flags TIME_BACKWARDS when the time does not advance
    (the state is then left untouched). Without time stamps dt is the nominal period."""
    dt_nom = x[ROW.dt_nom]
    dt = dt_nom
    if has_time:
        if x[ROW.has_t_prev] > 0.5:
            dt = (t_now - t_last[0]) * 1e-9
            if dt <= 0.0:
                return dt, False, _F_BACK
        t_last[0] = t_now
        x[ROW.has_t_prev] = 1.0
    flags = 0
    gap = dt > pv[_PI.gap_factor] * dt_nom
    if gap:
        flags |= _F_GAP
    elif abs(dt / dt_nom - 1.0) > pv[_PI.rate_tolerance]:
        flags |= _F_RATE
    return dt, gap, flags


@nb.njit(inline="always", **_JIT)
def _restart_after_gap(x, pv):
    """A gap restarts every window: detector, bias interval, calibration anchor, field and acc
    low-passes, lag anchor."""
    x[ROW.qs_started] = 0.0
    x[ROW.qs_steady] = 0.0
    x[ROW.qs_gyr_dev2] = 1.0
    x[ROW.qs_acc_dev2] = 1.0
    _end_bias_interval(x, pv[_PI.bias_end_guard_s])
    x[ROW.bm_has_anchor] = 0.0
    x[ROW.mr_smooth_ok] = 0.0
    x[ROW.acc_lp_ok] = 0.0
    x[ROW.ml_ok] = 0.0


@nb.njit(inline="always", **_JIT)
def _gyro_input_step(x, gx, gy, gz, dt, gap, flags, pv):
    """1. gyroscope input g rad/s: an invalid sample is replaced by the last valid one with extra process
    noise; a gap adds its own (and restarts every window).

    Returns (gyr_ok, raw rate g [3] rad/s, rate integrated w [3] rad/s (eq. 4.8), extra process
    variance rad², flags)."""
    gyr_ok = _valid3(gx, gy, gz, pv[_PI.gyr_range], 0.0)
    gap_sigma = pv[_PI.gap_rate_sigma]
    has_prev = x[ROW.has_gyr_prev] > 0.5
    extra_q = 0.0
    if not gyr_ok:
        flags |= _F_GYR_INV
        if has_prev:
            gx, gy, gz = x[ROW.gyr_prev], x[ROW.gyr_prev + 1], x[ROW.gyr_prev + 2]
        else:
            gx, gy, gz = 0.0, 0.0, 0.0
        extra_q += (gap_sigma * dt) ** 2
    if has_prev:
        px, py, pz = x[ROW.gyr_prev], x[ROW.gyr_prev + 1], x[ROW.gyr_prev + 2]
    else:
        px, py, pz = gx, gy, gz
    if gap:
        extra_q += (gap_sigma * (dt - x[ROW.dt_nom])) ** 2
        _restart_after_gap(x, pv)
    if pv[_PI.rate_average] > 0.5:  # the rate integrated (eq. 4.8)
        wx, wy, wz = 0.5 * (gx + px), 0.5 * (gy + py), 0.5 * (gz + pz)
    else:
        wx, wy, wz = gx, gy, gz
    if gyr_ok:
        x[ROW.gyr_prev], x[ROW.gyr_prev + 1], x[ROW.gyr_prev + 2] = gx, gy, gz
        x[ROW.has_gyr_prev] = 1.0
    return gyr_ok, gx, gy, gz, wx, wy, wz, extra_q, flags


@nb.njit(inline="always", **_JIT)
def _field_interval_step(x, dt, mag_ok, pv):
    """1. the s a field sample stands for: the time since the previous one (a slower magnetometer's
    sample covers several gyro steps), not dt; after a long absence just dt.

    Returns (dt_m s, long_absent: no field sample for more than mag_absent_s)."""
    absent_s = pv[_PI.mag_absent_s]
    dt_m = dt + x[ROW.mag_absent] if x[ROW.mag_absent] <= absent_s else dt
    x[ROW.mag_absent] = 0.0 if mag_ok else x[ROW.mag_absent] + dt
    return dt_m, x[ROW.mag_absent] > absent_s


@nb.njit(inline="always", **_JIT)
def _quasi_static_step(x, dt, dt_nom, gx, gy, gz, ax, ay, az, gyr_ok, acc_ok, blend, pv):
    """2. quasi-static detection (quasi_static.py) and the gravity magnitude as this accelerometer
    reads it (thesis' g_avg): raw rate g rad/s and specific force a m/s². Returns quasi_static."""
    qs_tau = pv[_PI.qs_tau]
    qs_gyr_dev = pv[_PI.qs_gyr_dev]
    qs_acc_dev = pv[_PI.qs_acc_dev]
    qs_rate = pv[_PI.qs_rate]
    qs_gyr_dev2, qs_acc_dev2 = qs_gyr_dev * qs_gyr_dev, qs_acc_dev * qs_acc_dev
    qs_min_s = pv[_PI.qs_min_s]
    gravity_tau = pv[_PI.gravity_tau]
    bgx, bgy, bgz = x[ROW.bg], x[ROW.bg + 1], x[ROW.bg + 2]
    quasi_static = False
    if gyr_ok and acc_ok:
        if x[ROW.qs_started] < 0.5:
            x[ROW.qs_gyr_mean], x[ROW.qs_gyr_mean + 1], x[ROW.qs_gyr_mean + 2] = gx, gy, gz
            x[ROW.qs_acc_mean], x[ROW.qs_acc_mean + 1], x[ROW.qs_acc_mean + 2] = ax, ay, az
            x[ROW.qs_gyr_dev2] = 4.0 * qs_gyr_dev2
            x[ROW.qs_acc_dev2] = 4.0 * qs_acc_dev2
            x[ROW.qs_started] = 1.0
        al = _alpha(dt, dt_nom, qs_tau, blend, 0)
        m0 = x[ROW.qs_gyr_mean] + al * (gx - x[ROW.qs_gyr_mean])
        m1 = x[ROW.qs_gyr_mean + 1] + al * (gy - x[ROW.qs_gyr_mean + 1])
        m2 = x[ROW.qs_gyr_mean + 2] + al * (gz - x[ROW.qs_gyr_mean + 2])
        x[ROW.qs_gyr_mean], x[ROW.qs_gyr_mean + 1], x[ROW.qs_gyr_mean + 2] = m0, m1, m2
        n0 = x[ROW.qs_acc_mean] + al * (ax - x[ROW.qs_acc_mean])
        n1 = x[ROW.qs_acc_mean + 1] + al * (ay - x[ROW.qs_acc_mean + 1])
        n2 = x[ROW.qs_acc_mean + 2] + al * (az - x[ROW.qs_acc_mean + 2])
        x[ROW.qs_acc_mean], x[ROW.qs_acc_mean + 1], x[ROW.qs_acc_mean + 2] = n0, n1, n2
        dg = (gx - m0) ** 2 + (gy - m1) ** 2 + (gz - m2) ** 2
        da = (ax - n0) ** 2 + (ay - n1) ** 2 + (az - n2) ** 2
        x[ROW.qs_gyr_dev2] += al * (dg - x[ROW.qs_gyr_dev2])
        x[ROW.qs_acc_dev2] += al * (da - x[ROW.qs_acc_dev2])
        rate = math.sqrt((m0 - bgx) ** 2 + (m1 - bgy) ** 2 + (m2 - bgz) ** 2)
        # quasi_static.mean_rate_limit: qs_rate plus qs_rate_sigmas of the bias estimate's largest σ
        bvar = max(x[ROW.bg_P], x[ROW.bg_P + 4], x[ROW.bg_P + 8])
        slow = rate < qs_rate + pv[_PI.qs_rate_sigmas] * math.sqrt(bvar)
        steady = x[ROW.qs_gyr_dev2] < qs_gyr_dev2 and x[ROW.qs_acc_dev2] < qs_acc_dev2 and slow
        x[ROW.qs_steady] = x[ROW.qs_steady] + dt if steady else 0.0
        quasi_static = x[ROW.qs_steady] >= qs_min_s
    else:
        x[ROW.qs_started] = 0.0
        x[ROW.qs_steady] = 0.0
        x[ROW.qs_gyr_dev2] = 1.0
        x[ROW.qs_acc_dev2] = 1.0
    if quasi_static:
        # gravity magnitude as this accelerometer reads it (thesis' g_avg)
        gn = math.sqrt(
            (x[ROW.qs_acc_mean] - x[ROW.ba]) ** 2
            + (x[ROW.qs_acc_mean + 1] - x[ROW.ba + 1]) ** 2
            + (x[ROW.qs_acc_mean + 2] - x[ROW.ba + 2]) ** 2
        )
        x[ROW.g_ref] += _alpha(dt, dt_nom, gravity_tau, blend, 1) * (gn - x[ROW.g_ref])
    return quasi_static


@nb.njit(inline="always", **_JIT)
def _gyro_bias_step(
    x, dt, dt_m, dt_nom, gx, gy, gz, ax, ay, az, mx, my, mz, acc_ok, mag_ok, quasi_static, long_absent, blend, pv
):
    """2. the node-side gyro bias (eq. 4.5–4.7, gyro_bias.py): low-passed up and field directions,
    the quasi-static interval's integral, its small EKF re-solved every bias_update_s (dt_m: the s
    the field sample stands for)."""
    gyro_noise = pv[_PI.gyro_noise]
    acc_noise = pv[_PI.acc_noise]
    mag_noise = pv[_PI.mag_noise]
    qs_tau = pv[_PI.qs_tau]
    vec_tau = pv[_PI.bias_vec_tau]
    bias_update_s = pv[_PI.bias_update_s]
    end_guard = pv[_PI.bias_end_guard_s]
    bias_rw = pv[_PI.bias_random_walk]
    angle_sigma = pv[_PI.qs_angle_sigma]
    norm_tol = pv[_PI.bias_mag_norm_tol]
    gravity = x[ROW.g_ref]
    rw = bias_rw * bias_rw * dt
    x[ROW.bg_P] += rw
    x[ROW.bg_P + 4] += rw
    x[ROW.bg_P + 8] += rw
    if not acc_ok:
        _end_bias_interval(x, end_guard)
    else:
        alv = _alpha(dt, dt_nom, vec_tau, blend, 2)
        an = math.sqrt(ax * ax + ay * ay + az * az)
        ux, uy, uz = ax / an, ay / an, az / an
        if x[ROW.bg_lp_started] < 0.5:
            x[ROW.bg_g_lp], x[ROW.bg_g_lp + 1], x[ROW.bg_g_lp + 2] = ux, uy, uz
            x[ROW.bg_lp_started] = 1.0
            x[ROW.bg_m_ok] = 1.0 if mag_ok else 0.0
            if mag_ok:
                mn = math.sqrt(mx * mx + my * my + mz * mz)
                x[ROW.bg_m_norm_lp] = mn
                x[ROW.bg_m_lp], x[ROW.bg_m_lp + 1], x[ROW.bg_m_lp + 2] = mx / mn, my / mn, mz / mn
        else:
            v0 = x[ROW.bg_g_lp] + alv * (ux - x[ROW.bg_g_lp])
            v1 = x[ROW.bg_g_lp + 1] + alv * (uy - x[ROW.bg_g_lp + 1])
            v2 = x[ROW.bg_g_lp + 2] + alv * (uz - x[ROW.bg_g_lp + 2])
            vn = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
            x[ROW.bg_g_lp], x[ROW.bg_g_lp + 1], x[ROW.bg_g_lp + 2] = v0 / vn, v1 / vn, v2 / vn
            if not mag_ok:
                if long_absent:
                    x[ROW.bg_m_ok] = 0.0
            elif x[ROW.bg_m_ok] < 0.5:
                mn = math.sqrt(mx * mx + my * my + mz * mz)
                x[ROW.bg_m_norm_lp] = mn
                x[ROW.bg_m_lp], x[ROW.bg_m_lp + 1], x[ROW.bg_m_lp + 2] = mx / mn, my / mn, mz / mn
                x[ROW.bg_m_ok] = 1.0
            else:
                mn = math.sqrt(mx * mx + my * my + mz * mz)
                alm = _alpha(dt_m, dt_nom, vec_tau, blend, 2)
                x[ROW.bg_m_norm_lp] += alm * (mn - x[ROW.bg_m_norm_lp])
                v0 = x[ROW.bg_m_lp] + alm * (mx / mn - x[ROW.bg_m_lp])
                v1 = x[ROW.bg_m_lp + 1] + alm * (my / mn - x[ROW.bg_m_lp + 1])
                v2 = x[ROW.bg_m_lp + 2] + alm * (mz / mn - x[ROW.bg_m_lp + 2])
                vn = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
                x[ROW.bg_m_lp], x[ROW.bg_m_lp + 1], x[ROW.bg_m_lp + 2] = v0 / vn, v1 / vn, v2 / vn
        if not quasi_static:
            _end_bias_interval(x, end_guard)
        elif x[ROW.bg_active] < 0.5:
            x[ROW.bg_active] = 1.0
            x[ROW.bg_T] = 0.0
            x[ROW.bg_since] = 0.0
            for i in range(3):
                x[ROW.bg_int + i] = 0.0
                x[ROW.bg_b0 + i] = x[ROW.bg + i]
                x[ROW.bg_g0 + i] = x[ROW.bg_g_lp + i]
                x[ROW.bg_m0 + i] = x[ROW.bg_m_lp + i]
            for i in range(9):
                x[ROW.bg_P0 + i] = x[ROW.bg_P + i]
            x[ROW.bg_m_norm0] = x[ROW.bg_m_norm_lp] if x[ROW.bg_m_ok] > 0.5 else 0.0
            x[ROW.bg_dev2] = x[ROW.qs_gyr_dev2]
            x[ROW.bg_since_solve] = 1e9
        else:
            x[ROW.bg_T] += dt
            x[ROW.bg_since] += dt
            x[ROW.bg_since_solve] += dt
            x[ROW.bg_dev2] = max(x[ROW.bg_dev2], x[ROW.qs_gyr_dev2])
            x[ROW.bg_int] += gx * dt
            x[ROW.bg_int + 1] += gy * dt
            x[ROW.bg_int + 2] += gz * dt
            if x[ROW.bg_since] >= bias_update_s:
                x[ROW.bg_since] = 0.0
                for i in range(3):  # kept in case motion follows closely (_end_bias_interval)
                    x[ROW.bg_prev + i] = x[ROW.bg + i]
                for i in range(9):
                    x[ROW.bg_P_prev + i] = x[ROW.bg_P + i]
                x[ROW.bg_since_solve] = 0.0
                Ti = x[ROW.bg_T]
                sway = max(x[ROW.bg_dev2] / 3.0 - gyro_noise * gyro_noise / dt, 0.0) * 2.0 * qs_tau / Ti
                _solve_interval(x, Ti, gyro_noise, acc_noise, gravity, vec_tau, mag_noise, norm_tol, angle_sigma, sway)


@nb.njit(inline="always", **_JIT)
def _get3(x, o):
    """The 3-vector in rows o.. of the state row x."""
    return x[o], x[o + 1], x[o + 2]


@nb.njit(inline="always", **_JIT)
def _set4(x, o, qw, qx, qy, qz):
    """Store a quaternion in rows o.. of the state row x."""
    x[o], x[o + 1], x[o + 2], x[o + 3] = qw, qx, qy, qz


@nb.njit(inline="always", **_JIT)
def _turn_anchor(x, o_q, o_t, dw, dx, dy, dz, dt):
    """Turn an anchor's rotation q_anchor_from_now (rows o_q) by the gyro step q_Δ, renormalised, and
    age it by dt (row o_t); returns the new rotation."""
    cw, cx, cy, cz = _qmul(x[o_q], x[o_q + 1], x[o_q + 2], x[o_q + 3], dw, dx, dy, dz)
    cw, cx, cy, cz = _normalize4(cw, cx, cy, cz)
    _set4(x, o_q, cw, cx, cy, cz)
    x[o_t] += dt
    return cw, cx, cy, cz


@nb.njit(inline="always", **_JIT)
def _strapdown(x, dt, wx, wy, wz, extra_q, pv):
    """3. the gyro step: rotation q_Δ = exp(ω̄ dt) with ω̄ = w − b (eq. 4.8), |ω̄| rad/s and the
    process variance rad² (eq. 4.10, plus extra_q). Returns (q_Δ [4], |ω̄|, variance)."""
    ox, oy, oz = wx - x[ROW.bg], wy - x[ROW.bg + 1], wz - x[ROW.bg + 2]
    omega_norm = math.sqrt(ox * ox + oy * oy + oz * oz)
    dw, dx, dy, dz = _expmap(ox * dt, oy * dt, oz * dt)
    qvar = _process_var(dt, omega_norm, pv) + extra_q
    return dw, dx, dy, dz, omega_norm, qvar


@nb.njit(inline="always", **_JIT)
def _predict_step(x, dw, dx, dy, dz, qvar, pv):
    """3. prediction (eq. 4.9–4.10): q⁻ = q ⊗ q_Δ, P⁻ = P + qvar·I (world-frame error, F = I);
    while converging the diagonal is kept at least converge_floor² (high gain).
    Returns (q⁻ [4], P⁻ upper triangle p00, p01, p02, p11, p12, p22)."""
    conv_floor2 = pv[_PI.converge_floor] ** 2
    qw, qx, qy, qz = _qmul(x[ROW.q], x[ROW.q + 1], x[ROW.q + 2], x[ROW.q + 3], dw, dx, dy, dz)
    qw, qx, qy, qz = _normalize4(qw, qx, qy, qz)
    p00 = x[ROW.P] + qvar
    p01 = x[ROW.P + 1]
    p02 = x[ROW.P + 2]
    p11 = x[ROW.P + 4] + qvar
    p12 = x[ROW.P + 5]
    p22 = x[ROW.P + 8] + qvar
    if not x[ROW.converged] > 0.5:  # high gain while converging: the prediction is not trusted
        p00, p11, p22 = max(p00, conv_floor2), max(p11, conv_floor2), max(p22, conv_floor2)
    return qw, qx, qy, qz, p00, p01, p02, p11, p12, p22


@nb.njit(inline="always", **_JIT)
def _mag_lag_step(x, dt, dt_m, gx, gy, gz, mx, my, mz, mag_ok, long_absent, dw, dx, dy, dz, pv):
    """The magnetometer lags the gyroscope: estimate the lag (mag_latency.MagLatency) from field
    samples mag_delay_span apart, and turn the reading m (µT) forward by the bias-corrected rate
    over it. Returns the turned field (unchanged when absent or without lag)."""
    mag_delay = pv[_PI.mag_delay]
    ml_max = pv[_PI.mag_delay_max]
    ml_tau = pv[_PI.mag_delay_tau]
    ml_sigma = pv[_PI.mag_delay_sigma]
    ml_span = pv[_PI.mag_delay_span]
    mag_noise = pv[_PI.mag_noise]
    wcx, wcy, wcz = gx - x[ROW.bg], gy - x[ROW.bg + 1], gz - x[ROW.bg + 2]
    lag = mag_delay
    if pv[_PI.mag_delay_estimate] > 0.5:
        if not mag_ok:
            if long_absent:
                x[ROW.ml_ok] = 0.0
            elif x[ROW.ml_ok] > 0.5:  # a short absence: keep turning the anchor
                _turn_anchor(x, ROW.ml_anchor_q, ROW.ml_anchor_t, dw, dx, dy, dz, dt)
        else:
            ux_, uy_, uz_ = mx - x[ROW.bm], my - x[ROW.bm + 1], mz - x[ROW.bm + 2]
            anchor = True
            if x[ROW.ml_ok] > 0.5:
                cw, cx, cy, cz = _turn_anchor(x, ROW.ml_anchor_q, ROW.ml_anchor_t, dw, dx, dy, dz, dt)
                if x[ROW.ml_anchor_t] < ml_span:
                    anchor = False
                else:
                    amx, amy, amz = _get3(x, ROW.ml_anchor_m)
                    px, py, pz = _rotate(cw, -cx, -cy, -cz, amx, amy, amz)
                    ex, ey, ez = ux_ - px, uy_ - py, uz_ - pz
                    dwx, dwy, dwz = (
                        wcx - x[ROW.ml_anchor_w],
                        wcy - x[ROW.ml_anchor_w + 1],
                        wcz - x[ROW.ml_anchor_w + 2],
                    )
                    vx_ = dwy * uz_ - dwz * uy_
                    vy_ = dwz * ux_ - dwx * uz_
                    vz_ = dwx * uy_ - dwy * ux_
                    f_ml = math.exp(-x[ROW.ml_anchor_t] / ml_tau)
                    x[ROW.ml_num] = f_ml * x[ROW.ml_num] + (ex * vx_ + ey * vy_ + ez * vz_)
                    x[ROW.ml_den] = f_ml * x[ROW.ml_den] + (vx_ * vx_ + vy_ * vy_ + vz_ * vz_)
                    den0 = 2.0 * mag_noise * mag_noise / dt_m / (ml_sigma * ml_sigma)
                    est = (x[ROW.ml_num] + mag_delay * den0) / (x[ROW.ml_den] + den0)
                    x[ROW.ml_lag] = min(max(est, 0.0), ml_max)
            if anchor:
                x[ROW.ml_anchor_m], x[ROW.ml_anchor_m + 1], x[ROW.ml_anchor_m + 2] = ux_, uy_, uz_
                x[ROW.ml_anchor_w], x[ROW.ml_anchor_w + 1], x[ROW.ml_anchor_w + 2] = wcx, wcy, wcz
                _set4(x, ROW.ml_anchor_q, 1.0, 0.0, 0.0, 0.0)
                x[ROW.ml_anchor_t] = 0.0
                x[ROW.ml_ok] = 1.0
        lag = x[ROW.ml_lag]
    if mag_ok and lag > 0.0:
        lw, lx, ly, lz = _expmap(wcx * lag, wcy * lag, wcz * lag)
        mx, my, mz = _rotate(lw, -lx, -ly, -lz, mx, my, mz)
    return mx, my, mz


@nb.njit(inline="always", **_JIT)
def _tilt_update(p00, p01, p02, p11, p12, p22, zx, zy, r):
    """The tilt block of the joint update (H = [I2 0]): residual z [2] rad, variance r rad² per axis,
    on the prior P (upper triangle). Returns (correction d [3] rad, posterior upper triangle [6])."""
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
    return d0, d1, d2, a00, a01, a02, a11, a12, a22


@nb.njit(inline="always", **_JIT)
def _acc_carry(x, dw, dx, dy, dz):
    """Carry the specific force's low-pass by the gyro step q_Δ (no accelerometer sample)."""
    if x[ROW.acc_lp_ok] > 0.5:
        lpx, lpy, lpz = _rotate(dw, -dx, -dy, -dz, x[ROW.acc_lp], x[ROW.acc_lp + 1], x[ROW.acc_lp + 2])
        x[ROW.acc_lp], x[ROW.acc_lp + 1], x[ROW.acc_lp + 2] = lpx, lpy, lpz


@nb.njit(inline="always", **_JIT)
def _acc_step(x, dt, dt_nom, ax, ay, az, dw, dx, dy, dz, qw, qx, qy, qz, tilt_var, converged, blend, pv):
    """4. accelerometer (eq. 4.11–4.17) on the online-calibrated reading a − b_a (a m/s², valid):
    gyro-carried low-pass of the specific force (acc_update.AccPrefilter), the residual of the
    low-passed reading after convergence (eq. 4.13 covariance on low-passed evidence) or of the unit
    reading while converging (eq. 4.12); q⁻ the prediction, tilt_var its larger tilt variance rad².

    Returns (residual z [2] rad, variance r rad², unit reading [3], disturbed, converging residual?)."""
    acc_variance = pv[_PI.acc_variance]
    acc_pre_tau = pv[_PI.acc_prefilter_tau]
    acc_linear = pv[_PI.acc_linear_residual] > 0.5
    acc_scale = pv[_PI.acc_scale]
    acc_threshold = pv[_PI.acc_threshold]
    acc_thr_sig = pv[_PI.acc_threshold_sigmas]
    acc_norm_scale = pv[_PI.acc_norm_scale]
    acc_norm_thr = pv[_PI.acc_norm_threshold]
    ekf1 = pv[_PI.ekf1_mode] > 0.5
    gravity = x[ROW.g_ref]
    has_za = False
    cax, cay, caz = ax - x[ROW.ba], ay - x[ROW.ba + 1], az - x[ROW.ba + 2]
    a_norm = math.sqrt(cax * cax + cay * cay + caz * caz)
    aux, auy, auz = cax / a_norm, cay / a_norm, caz / a_norm
    # gyro-carried low-pass of the specific force (carry by q_Δ, blend in the sample)
    if x[ROW.acc_lp_ok] < 0.5:
        x[ROW.acc_lp], x[ROW.acc_lp + 1], x[ROW.acc_lp + 2] = cax, cay, caz
        x[ROW.acc_lp_ok] = 1.0
    lpx, lpy, lpz = _rotate(dw, -dx, -dy, -dz, x[ROW.acc_lp], x[ROW.acc_lp + 1], x[ROW.acc_lp + 2])
    al_pre = _alpha(dt, dt_nom, acc_pre_tau, blend, 3) if acc_pre_tau > 0.0 else 1.0
    # eq. 4.13 evidence: innovation of the raw sample, low-passed like the measurement
    wax, way, waz = _rotate(qw, qx, qy, qz, cax, cay, caz)
    e_a = math.sqrt(way * way + wax * wax) / gravity
    x[ROW.acc_e_lp] += al_pre * (e_a - x[ROW.acc_e_lp])
    if converged:
        thr = acc_threshold + acc_thr_sig * math.sqrt(tilt_var)
        dens = acc_variance + acc_scale * max(x[ROW.acc_e_lp] - thr, 0.0)
    else:
        dens = acc_variance
    lpx, lpy, lpz = lpx + al_pre * (cax - lpx), lpy + al_pre * (cay - lpy), lpz + al_pre * (caz - lpz)
    x[ROW.acc_lp], x[ROW.acc_lp + 1], x[ROW.acc_lp + 2] = lpx, lpy, lpz
    if converged and not ekf1:  # residual of the low-passed specific force
        wax, way, waz = _rotate(qw, qx, qy, qz, lpx, lpy, lpz)
        if acc_linear:
            zx, zy = way / gravity, -wax / gravity
        else:  # exact angle of the unit vector (eq. 4.11 as written), kept for comparison
            zx, zy = way, -wax
            sn = math.sqrt(zx * zx + zy * zy)
            ang = math.atan2(sn, waz)
            kk = ang / max(sn, 1e-12) if sn > 1e-12 else 1.0 / math.sqrt(wax * wax + way * way + waz * waz)
            zx *= kk
            zy *= kk
    else:  # eq. 4.12, exact-angle residual of the unit reading
        wax, way, waz = _rotate(qw, qx, qy, qz, aux, auy, auz)
        zx, zy = way, -wax
        sn = math.sqrt(zx * zx + zy * zy)
        ang = math.atan2(sn, waz)
        kk = ang / max(sn, 1e-12) if sn > 1e-12 else 1.0
        zx *= kk
        zy *= kk
        has_za = True
        dens = acc_variance + acc_norm_scale * max(abs(a_norm - gravity) - acc_norm_thr, 0.0)
    return zx, zy, dens / dt, aux, auy, auz, dens > acc_variance, has_za


@nb.njit(inline="always", **_JIT)
def _scalar_update(d0, d1, d2, a00, a01, a02, a11, a12, a22, h0, h1, h2, z, r):
    """One scalar measurement in sequential form: residual z (relative to the prediction) with row
    H = [h0, h1, h2] and variance r, applied after the correction d so far, on its posterior A (upper
    triangle). Returns (d [3], A [6]), A = (I − K H) A symmetrised."""
    innov = z - (h0 * d0 + h1 * d1 + h2 * d2)
    # PHᵀ
    ph0 = a00 * h0 + a01 * h1 + a02 * h2
    ph1 = a01 * h0 + a11 * h1 + a12 * h2
    ph2 = a02 * h0 + a12 * h1 + a22 * h2
    sm = h0 * ph0 + h1 * ph1 + h2 * ph2 + r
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
    return d0, d1, d2, b00, b01, b02, b11, b12, b22


@nb.njit(inline="always", **_JIT)
def _field_update_3d_step(x, qw, qx, qy, qz, mux, muy, muz, d0, d1, d2, a00, a01, a02, a11, a12, a22, dt_m, pv):
    """5. EKF#1 (thesis): full 3-D update of the unit field u (sensor frame) against the reference
    m_n = [0, √(m_x² + m_y²), m_z] reset from the previous field, after the acc update (d, A).
    Returns (d [3], A upper triangle [6], heading residual rad while converging)."""
    if x[ROW.mr_smooth_ok] < 0.5:
        x[ROW.mr_m_fast], x[ROW.mr_m_fast + 1], x[ROW.mr_m_fast + 2] = mux, muy, muz
        x[ROW.mr_smooth_ok] = 1.0
    pfx, pfy, pfz = _get3(x, ROW.mr_m_fast)
    vx, vy, vz = _rotate(qw, qx, qy, qz, pfx, pfy, pfz)
    rx, ry, rz = 0.0, math.sqrt(vx * vx + vy * vy), vz
    uxw, uyw, uzw = _rotate(qw, qx, qy, qz, mux, muy, muz)
    czm = math.atan2(uxw, uyw)
    rm = pv[_PI.mag_variance] / dt_m
    for row in range(3):
        if row == 0:
            h0, h1, h2_, yv = 0.0, -rz, ry, uxw - rx
        elif row == 1:
            h0, h1, h2_, yv = rz, 0.0, -rx, uyw - ry
        else:
            h0, h1, h2_, yv = -ry, rx, 0.0, uzw - rz
        d0, d1, d2, a00, a01, a02, a11, a12, a22 = _scalar_update(
            d0, d1, d2, a00, a01, a02, a11, a12, a22, h0, h1, h2_, yv, rm
        )
    x[ROW.mr_m_fast], x[ROW.mr_m_fast + 1], x[ROW.mr_m_fast + 2] = mux, muy, muz
    return d0, d1, d2, a00, a01, a02, a11, a12, a22, czm


@nb.njit(inline="always", **_JIT)
def _mag_evidence_step(x, dt_m, dt_nom, dw, dx, dy, dz, mux, muy, muz, n, upx, upy, upz, sin_innov_thr, blend, pv):
    """5. magnetometer evidence (mag_reference.py, eq. 4.19 and 4.21): the gyro-carried fast and
    slow low-passes of the unit field u (norm n µT), the 4.19 residual angle between them and the
    inclination's change against the predicted up. Returns (residual rad, inclination change rad,
    dip rad, the slow blend factor)."""
    if x[ROW.mr_smooth_ok] < 0.5:  # start from the sample as it was one step back: 4.19 carries it here
        bx, by, bz = _rotate(dw, dx, dy, dz, mux, muy, muz)
        x[ROW.mr_m_fast], x[ROW.mr_m_fast + 1], x[ROW.mr_m_fast + 2] = bx, by, bz
        x[ROW.mr_m_slow], x[ROW.mr_m_slow + 1], x[ROW.mr_m_slow + 2] = bx, by, bz
        x[ROW.mr_n_fast] = n
        x[ROW.mr_incl_slow] = _angle_vec(upx, upy, upz, mux, muy, muz)
        x[ROW.mr_smooth_ok] = 1.0
    a_fast = _alpha(dt_m, dt_nom, pv[_PI.mag_fast_tau], blend, 4)
    a_slow = _alpha(dt_m, dt_nom, pv[_PI.mag_slow_tau], blend, 5)
    # fast: carry by eq. 4.19 then blend the sample
    pfx, pfy, pfz = _get3(x, ROW.mr_m_fast)
    fx, fy, fz = _rotate(dw, -dx, -dy, -dz, pfx, pfy, pfz)
    fx, fy, fz = fx + a_fast * (mux - fx), fy + a_fast * (muy - fy), fz + a_fast * (muz - fz)
    fn = math.sqrt(fx * fx + fy * fy + fz * fz)
    fx, fy, fz = fx / fn, fy / fn, fz / fn
    x[ROW.mr_m_fast], x[ROW.mr_m_fast + 1], x[ROW.mr_m_fast + 2] = fx, fy, fz
    # slow: prediction of the previous field (eq. 4.19) and its residual
    psx, psy, psz = _get3(x, ROW.mr_m_slow)
    sx, sy, sz = _rotate(dw, -dx, -dy, -dz, psx, psy, psz)
    sn_ = math.sqrt(sx * sx + sy * sy + sz * sz)
    # 4.19 residual angle; below its threshold only comparisons use it, so the
    # sine (|a × b|, same order) stands in and the atan2 is skipped
    psx, psy, psz = sx / sn_, sy / sn_, sz / sn_
    rcx = fy * psz - fz * psy
    rcy = fz * psx - fx * psz
    rcz = fx * psy - fy * psx
    rsin = math.sqrt(rcx * rcx + rcy * rcy + rcz * rcz)
    rcos = fx * psx + fy * psy + fz * psz
    if rcos > 0.0 and rsin < sin_innov_thr:
        residual = rsin
    else:
        residual = math.atan2(rsin, rcos)
    sx, sy, sz = sx + a_slow * (fx - sx), sy + a_slow * (fy - sy), sz + a_slow * (fz - sz)
    sn_ = math.sqrt(sx * sx + sy * sy + sz * sz)
    x[ROW.mr_m_slow], x[ROW.mr_m_slow + 1], x[ROW.mr_m_slow + 2] = sx / sn_, sy / sn_, sz / sn_
    x[ROW.mr_n_fast] += a_fast * (n - x[ROW.mr_n_fast])
    incl = _angle_vec(upx, upy, upz, fx, fy, fz)
    incl_change = abs(incl - x[ROW.mr_incl_slow])
    x[ROW.mr_incl_slow] += a_slow * (incl - x[ROW.mr_incl_slow])
    dip = 0.5 * math.pi - incl
    return residual, incl_change, dip, a_slow


@nb.njit(inline="always", **_JIT)
def _mag_gate_step(
    x, dt_m, dt_nom, mux, muy, muz, n, aux, auy, auz, acc_ok, upx, upy, upz, residual, incl_change, dip, a_slow,
    omega_norm, converged, blend, pv,
):  # fmt: skip
    """5. magnetic reference and gate (mag_reference.MagReference.observe): the reference norm and
    dip, averaged over mag_init_s, then followed while the field agrees; the adaptive density of
    eq. 4.20 (|ω̄| ≤ μ) or 4.21; a field off the reference is rejected until a stable new one
    replaces it (or re-seats an unconfirmed one). Returns (use, ref_reset, density rad²·s, disturbed)."""
    mag_variance = pv[_PI.mag_variance]
    mag_innov_thr = pv[_PI.mag_innov_threshold]
    norm_gate = pv[_PI.mag_norm_gate]
    dip_gate = pv[_PI.mag_dip_gate]
    use = True
    ref_reset = False
    disturbed = False
    if x[ROW.mr_ready] < 0.5:
        if acc_ok:
            dotp = aux * mux + auy * muy + auz * muz
        else:
            dotp = upx * mux + upy * muy + upz * muz
        x[ROW.mr_init_norm_sum] += n
        x[ROW.mr_init_dip_sum] += math.asin(min(max(dotp, -1.0), 1.0))
        x[ROW.mr_init_count] += 1.0
        x[ROW.mr_init_time] += dt_m
        if x[ROW.mr_init_time] >= pv[_PI.mag_init_s]:
            x[ROW.mr_n_ref] = x[ROW.mr_init_norm_sum] / x[ROW.mr_init_count]
            x[ROW.mr_dip_ref] = x[ROW.mr_init_dip_sum] / x[ROW.mr_init_count]
            x[ROW.mr_ready] = 1.0
        mdens = mag_variance
    else:
        if omega_norm <= pv[_PI.mag_mu]:
            mdens = mag_variance + pv[_PI.mag_innov_scale] * max(residual - mag_innov_thr, 0.0)
        else:
            mdens = mag_variance + pv[_PI.mag_incl_scale] * max(incl_change - pv[_PI.mag_incl_threshold], 0.0)
        gated = abs(x[ROW.mr_n_fast] / x[ROW.mr_n_ref] - 1.0) > norm_gate or abs(dip - x[ROW.mr_dip_ref]) > dip_gate
        if not gated:
            x[ROW.mr_reject_time] = 0.0
            x[ROW.mr_cand_time] = 0.0
            if converged:  # accepted against an unconverged up says nothing of the reference
                x[ROW.mr_confirm_time] += dt_m
            if mdens <= 2.0 * mag_variance:
                a_ref = _alpha(dt_m, dt_nom, pv[_PI.mag_ref_tau], blend, 6)
                x[ROW.mr_n_ref] += a_ref * (x[ROW.mr_n_fast] - x[ROW.mr_n_ref])
                x[ROW.mr_dip_ref] += a_ref * (dip - x[ROW.mr_dip_ref])
            if mdens > 2.0 * mag_variance:
                disturbed = True
        else:
            disturbed = True
            x[ROW.mr_reject_time] += dt_m
            stable = (
                x[ROW.mr_cand_time] > 0.0
                and abs(x[ROW.mr_n_fast] / x[ROW.mr_cand_norm] - 1.0) < 0.5 * norm_gate
                and abs(dip - x[ROW.mr_cand_dip]) < 0.5 * dip_gate
                and residual < mag_innov_thr
            )
            if stable:
                x[ROW.mr_cand_norm] += a_slow * (x[ROW.mr_n_fast] - x[ROW.mr_cand_norm])
                x[ROW.mr_cand_dip] += a_slow * (dip - x[ROW.mr_cand_dip])
                x[ROW.mr_cand_time] += dt_m
            else:
                x[ROW.mr_cand_norm] = x[ROW.mr_n_fast]
                x[ROW.mr_cand_dip] = dip
                x[ROW.mr_cand_time] = dt_m
            new_field = (
                x[ROW.mr_reject_time] >= pv[_PI.mag_max_reject_s] and x[ROW.mr_cand_time] >= pv[_PI.mag_new_field_s]
            )
            # never confirmed: re-seat norm and dip on the stable field, keep ψ_ref
            reseat = (
                converged
                and x[ROW.mr_confirm_time] < pv[_PI.mag_confirm_s]
                and x[ROW.mr_cand_time] >= pv[_PI.mag_reseat_s]
            )
            if new_field or reseat:
                x[ROW.mr_n_ref] = x[ROW.mr_cand_norm]
                x[ROW.mr_dip_ref] = x[ROW.mr_cand_dip]
                x[ROW.mr_reject_time] = 0.0
                x[ROW.mr_cand_time] = 0.0
                ref_reset = new_field
            else:
                use = False
    return use, ref_reset, mdens, disturbed


@nb.njit(inline="always", **_JIT)
def _heading_residual_step(x, qw, qx, qy, qz, mux, muy, muz, ref_reset, pv):
    """5. heading residual (mag_update.heading_residual) of the unit field u against ψ_ref, and its
    measurement row H = [hx, hy, 1] (hx = hy = 0 with mag_heading_only); on a reference reset the
    smoothed field's current heading becomes ψ_ref (residual 0). Returns (zm rad, hx, hy, h² the
    field's horizontal fraction squared)."""
    uxw, uyw, uzw = _rotate(qw, qx, qy, qz, mux, muy, muz)
    h2 = uxw * uxw + uyw * uyw
    psi = x[ROW.mr_psi_ref]
    if psi == 0.0:
        zm = math.atan2(uxw, uyw)
    else:  # heading relative to ψ_ref without wrapping: turn u by −ψ_ref first
        cp, sp = math.cos(psi), math.sin(psi)
        zm = math.atan2(uxw * cp - uyw * sp, uyw * cp + uxw * sp)
    if pv[_PI.mag_heading_only] > 0.5:
        hx, hy = 0.0, 0.0
    else:
        hx = -uzw * uxw / h2
        hy = -uzw * uyw / h2
    if ref_reset:  # the smoothed field's current heading becomes the reference
        pfx, pfy, pfz = _get3(x, ROW.mr_m_fast)
        fwx, fwy, _ = _rotate(qw, qx, qy, qz, pfx, pfy, pfz)
        x[ROW.mr_psi_ref] = math.atan2(fwx, fwy)
        zm = 0.0
    return zm, hx, hy, h2


@nb.njit(inline="always", **_JIT)
def _heading_update(d0, d1, d2, a00, a01, a02, a11, a12, a22, hx, hy, zm, rm):
    """The heading block of the joint update in sequential form: residual zm rad relative to the acc
    correction d, H = [hx, hy, 1], variance rm rad², on the acc posterior A (upper triangle).
    Returns (d [3], A [6])."""
    return _scalar_update(d0, d1, d2, a00, a01, a02, a11, a12, a22, hx, hy, 1.0, zm, rm)


@nb.njit(inline="always", **_JIT)
def _mag_carry(x, dw, dx, dy, dz, long_absent):
    """No field sample: carry the smoothed fields by the gyroscope (eq. 4.19) for a short absence,
    restart them after a long one."""
    if long_absent or x[ROW.mr_smooth_ok] < 0.5:
        x[ROW.mr_smooth_ok] = 0.0
    else:
        for o in (ROW.mr_m_fast, ROW.mr_m_slow):
            vx, vy, vz = _rotate(dw, -dx, -dy, -dz, x[o], x[o + 1], x[o + 2])
            vn = math.sqrt(vx * vx + vy * vy + vz * vz)
            x[o], x[o + 1], x[o + 2] = vx / vn, vy / vn, vz / vn


@nb.njit(inline="always", **_JIT)
def _apply_step(x, qw, qx, qy, qz, d0, d1, d2, a00, a01, a02, a11, a12, a22):
    """6. apply the fused correction d rad to the prediction q⁻ multiplicatively, renormalise, and
    store q and the posterior covariance A (upper triangle). Returns the new q."""
    ew, ex, ey, ez = _expmap(d0, d1, d2)
    qw, qx, qy, qz = _qmul(ew, ex, ey, ez, qw, qx, qy, qz)
    qw, qx, qy, qz = _normalize4(qw, qx, qy, qz)
    x[ROW.q], x[ROW.q + 1], x[ROW.q + 2], x[ROW.q + 3] = qw, qx, qy, qz
    x[ROW.P], x[ROW.P + 1], x[ROW.P + 2] = a00, a01, a02
    x[ROW.P + 3], x[ROW.P + 4], x[ROW.P + 5] = a01, a11, a12
    x[ROW.P + 6], x[ROW.P + 7], x[ROW.P + 8] = a02, a12, a22
    return qw, qx, qy, qz


@nb.njit(inline="always", **_JIT)
def _convergence_step(x, dt, dt_m, dt_nom, converged, has_za, cza0, cza1, has_zm, czm, blend, pv):
    """6. initial convergence: converged once the low-passed tilt (cza, if has_za) and heading (czm,
    if has_zm) residuals seen while converging are below converge_sigma (or after converge_max_s);
    converge again when the posterior tilt σ grows past 3·converge_sigma (e.g. a long gap)."""
    conv_sigma = pv[_PI.converge_sigma]
    conv_s = pv[_PI.converge_s]
    tilt_sigma = math.sqrt(max(x[ROW.P], x[ROW.P + 4]))
    if not converged:  # converged once the low-passed residuals are small
        a_c = _alpha(dt, dt_nom, conv_s, blend, 7)
        first = x[ROW.conv_age] == 0.0
        if has_za:
            if first:
                x[ROW.conv_za], x[ROW.conv_za + 1] = cza0, cza1
            else:
                x[ROW.conv_za] += a_c * (cza0 - x[ROW.conv_za])
                x[ROW.conv_za + 1] += a_c * (cza1 - x[ROW.conv_za + 1])
        if has_zm:  # heading residuals come once per field sample (dt_m apart)
            a_m = _alpha(dt_m, dt_nom, conv_s, blend, 7)
            x[ROW.conv_zm] = czm if first else x[ROW.conv_zm] + a_m * (czm - x[ROW.conv_zm])
        x[ROW.conv_age] += dt
        small = max(abs(x[ROW.conv_za]), abs(x[ROW.conv_za + 1])) < conv_sigma and abs(x[ROW.conv_zm]) < conv_sigma
        if (small and x[ROW.conv_age] >= 2.0 * conv_s) or x[ROW.conv_age] >= pv[_PI.converge_max_s]:
            x[ROW.converged] = 1.0
    elif tilt_sigma > 3.0 * conv_sigma:  # lost (e.g. a long gap): converge again
        x[ROW.converged] = 0.0
        x[ROW.conv_age] = 0.0


@nb.njit(inline="always", **_JIT)
def _motion_bias_step(x, qw, qx, qy, qz, d0, d1, quasi_static, pv):
    """6. option, gyro bias during motion (gyro_bias.motion_bias_step, off while bias_motion_tau is 0):
    outside quasi-static intervals, once converged, the bias takes back the tilt part (d0, d1 rad,
    world) of the correction, turned into the sensor frame by q, with time constant bias_motion_tau."""
    tau = pv[_PI.bias_motion_tau]
    if tau > 0.0 and x[ROW.converged] > 0.5 and not quasi_static:
        e0, e1, e2 = _rotate(qw, -qx, -qy, -qz, d0, d1, 0.0)
        x[ROW.bg] -= e0 / tau
        x[ROW.bg + 1] -= e1 / tau
        x[ROW.bg + 2] -= e2 / tau


@nb.njit(inline="always", **_JIT)
def _acc_calib_update(x, dt, quasi_static, acc_disturbed, qw, qx, qy, qz, tilt_var, pv):
    """7. accelerometer bias (online_calibration.AccBiasEstimator, eq. 4.18): one Gauss–Newton step
    per acc_calib_interval_s of undisturbed quasi-static time, against the corrected up."""
    if pv[_PI.acc_calib] > 0.5 and quasi_static and not acc_disturbed:
        x[ROW.ba_qs_time] += dt
        if x[ROW.ba_qs_time] >= pv[_PI.acc_calib_interval_s]:
            step_time = x[ROW.ba_qs_time]
            x[ROW.ba_qs_time] = 0.0
            gx2, gy2, gz2 = _rotate(qw, -qx, -qy, -qz, 0.0, 0.0, 1.0)
            _acc_calib_step(x, step_time, gx2, gy2, gz2, tilt_var, pv)
    else:
        x[ROW.ba_qs_time] = 0.0


@nb.njit(inline="always", **_JIT)
def _set_mag_anchor(x, mx, my, mz):
    """The hard-iron estimator's new anchor: this field sample m µT, no rotation since."""
    x[ROW.bm_anchor_m], x[ROW.bm_anchor_m + 1], x[ROW.bm_anchor_m + 2] = mx, my, mz
    _set4(x, ROW.bm_anchor_q, 1.0, 0.0, 0.0, 0.0)
    x[ROW.bm_anchor_time] = 0.0


@nb.njit(inline="always", **_JIT)
def _mag_calib_update(x, dt, dt_m, mx, my, mz, mag_ok, long_absent, dw, dx, dy, dz, tan_half, tan_quarter, pv):
    """7. magnetometer hard iron (online_calibration.MagBiasEstimator, eq. 4.18): the field m µT
    (lag-compensated) against the anchor sample turned by the gyro; a Gauss–Newton step once the
    sensor turned mag_bias_angle (tan_half = tan(θ/2), tan_quarter = tan(θ/4)) or after
    mag_bias_max_s. A changed applied offset restarts the field smoothing."""
    if not mag_ok:
        if long_absent:
            x[ROW.bm_has_anchor] = 0.0
        elif x[ROW.bm_has_anchor] > 0.5:  # keep turning the anchor until the next field sample
            _turn_anchor(x, ROW.bm_anchor_q, ROW.bm_anchor_time, dw, dx, dy, dz, dt)
    elif x[ROW.bm_has_anchor] < 0.5:
        _set_mag_anchor(x, mx, my, mz)
        x[ROW.bm_has_anchor] = 1.0
    else:
        cw, cx, cy, cz = _turn_anchor(x, ROW.bm_anchor_q, ROW.bm_anchor_time, dw, dx, dy, dz, dt)
        vn = math.sqrt(cx * cx + cy * cy + cz * cz)
        # turn ≥ θ  ⇔  |v| ≥ tan(θ/2)·|w|  (no atan2 per sample)
        if vn >= tan_half * abs(cw) or x[ROW.bm_anchor_time] >= pv[_PI.mag_bias_max_s]:
            turn = 2.0 * math.atan2(vn, abs(cw))
            if vn >= tan_quarter * abs(cw):
                if _mag_calib_step(x, mx, my, mz, turn, dt_m, pv):
                    x[ROW.mr_smooth_ok] = 0.0
            _set_mag_anchor(x, mx, my, mz)


@nb.njit(inline="always", **_JIT)
def _blend_factors(X, pv):
    """Low-pass blend factors 1 − exp(−dt/τ) [S, 2·_N_AL] of the 8 time constants (see _alpha) at each
    sensor's nominal correction period and at twice it (computed once per block)."""
    S = X.shape[0]
    al_nom = np.empty((S, 2 * _N_AL))
    taus = (
        pv[_PI.qs_tau], pv[_PI.gravity_tau], pv[_PI.bias_vec_tau], max(pv[_PI.acc_prefilter_tau], 1e-300),
        pv[_PI.mag_fast_tau], pv[_PI.mag_slow_tau], pv[_PI.mag_ref_tau], pv[_PI.converge_s],
    )  # fmt: skip
    for s in range(S):
        for i in range(_N_AL):
            al_nom[s, i] = 1.0 - math.exp(-X[s, ROW.dt_nom] * X[s, ROW.win_k] / taus[i])
            al_nom[s, _N_AL + i] = 1.0 - math.exp(-2.0 * X[s, ROW.dt_nom] * X[s, ROW.win_k] / taus[i])
    return al_nom


@nb.njit(**_JIT)
def _run_block(X, t_prev, gyr, acc, mag, t_ns, has_time, params, out_q, out_P, out_b, out_flags):
    """Run EKF#2 over a block: X [S, N_ROWS] (in/out), t_prev [S] int64 (in/out), gyr/acc/mag [T, S, 3],
    t_ns [T, S] int64 (ignored unless has_time), params the params vector; outputs [T, S, 4|9|3] and [T, S]."""
    T = gyr.shape[0]
    S = gyr.shape[1]

    pv = _as_tuple(params, _N_PARAMS)  # constants of the loop
    # blend factors at each sensor's nominal correction period (recomputed only for an off-nominal one)
    al_nom = _blend_factors(X, pv)
    # constants of the 4.19 residual and the hard-iron turn test (not per sample)
    sin_innov_thr = math.sin(pv[_PI.mag_innov_threshold])
    tan_half = math.tan(0.5 * pv[_PI.mag_bias_angle])
    tan_quarter = math.tan(0.25 * pv[_PI.mag_bias_angle])
    for t in range(T):
        for s in range(S):
            x = _ptr(X, s)  # sensor s's state row
            blend = _ptr(al_nom, s)
            # ---- 1. inputs and time
            dt, gap, flags = _time_step(x, t_ns[t, s] if has_time else 0, _ptr(t_prev, s), has_time, pv)
            if dt <= 0.0:  # time not advancing: the state is left untouched
                _output_state(x, t, s, out_q, out_P, out_b)
                out_flags[t, s] = flags
                continue
            gx, gy, gz = gyr[t, s, 0], gyr[t, s, 1], gyr[t, s, 2]
            ax, ay, az = acc[t, s, 0], acc[t, s, 1], acc[t, s, 2]
            mx, my, mz = mag[t, s, 0], mag[t, s, 1], mag[t, s, 2]
            acc_ok = _valid3(ax, ay, az, pv[_PI.acc_range], pv[_PI.acc_min_norm])
            mag_ok = _valid3(mx, my, mz, pv[_PI.mag_range], pv[_PI.mag_min_norm])
            gyr_ok, gx, gy, gz, wx, wy, wz, extra_q, flags = _gyro_input_step(x, gx, gy, gz, dt, gap, flags, pv)
            # ---- 1b. strapdown window: correct once per win_k samples, integrate the gyro at every one
            dt_nom = x[ROW.dt_nom]
            windowed = x[ROW.win_k] > 1.5
            sample_flags = flags
            if windowed:
                _window_add(x, dt, gx, gy, gz, wx, wy, wz, ax, ay, az, acc_ok, mx, my, mz, mag_ok, extra_q, pv)
                sample_flags |= (0 if acc_ok else _F_ACC_INV) | (0 if mag_ok else _F_MAG_INV)
                if x[ROW.win_n] < x[ROW.win_k]:
                    _window_output(x, t, s, out_q, out_P, out_b)
                    out_flags[t, s] = sample_flags | int(x[ROW.win_flags])
                    continue
                w_dt, gx, gy, gz, ax, ay, az, mx, my, mz, dw, dx, dy, dz, omega_norm, qvar = _window_close(
                    x, dt_nom * x[ROW.win_k]
                )
                dt, dt_nom = w_dt, dt_nom * x[ROW.win_k]
                gyr_ok = True  # held samples are in qvar
                acc_ok = _valid3(ax, ay, az, pv[_PI.acc_range], pv[_PI.acc_min_norm])
                mag_ok = _valid3(mx, my, mz, pv[_PI.mag_range], pv[_PI.mag_min_norm])
                flags = 0
            dt_m, long_absent = _field_interval_step(x, dt, mag_ok, pv)
            # ---- 2. node side: quasi-static detection, gravity magnitude, gyro bias (eq. 4.5–4.7)
            quasi_static = _quasi_static_step(x, dt, dt_nom, gx, gy, gz, ax, ay, az, gyr_ok, acc_ok, blend, pv)
            if quasi_static:
                flags |= _F_QS
            _gyro_bias_step(
                x, dt, dt_m, dt_nom, gx, gy, gz, ax, ay, az, mx, my, mz, acc_ok, mag_ok, quasi_static, long_absent,
                blend, pv,
            )  # fmt: skip
            # ---- 3. prediction (eq. 4.8–4.10)
            if not windowed:  # (windowed: the window's rotation, mean rate and variance)
                dw, dx, dy, dz, omega_norm, qvar = _strapdown(x, dt, wx, wy, wz, extra_q, pv)
            qw, qx, qy, qz, p00, p01, p02, p11, p12, p22 = _predict_step(x, dw, dx, dy, dz, qvar, pv)
            converged = x[ROW.converged] > 0.5
            has_za, has_zm = False, False  # residuals seen while converging
            cza0, cza1, czm = 0.0, 0.0, 0.0
            # ---- magnetometer lag (mag_latency.MagLatency), then turn the reading forward over it
            mx, my, mz = _mag_lag_step(x, dt, dt_m, gx, gy, gz, mx, my, mz, mag_ok, long_absent, dw, dx, dy, dz, pv)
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
                zx, zy, r, aux, auy, auz, acc_disturbed, has_za = _acc_step(
                    x, dt, dt_nom, ax, ay, az, dw, dx, dy, dz, qw, qx, qy, qz, tilt_var, converged, blend, pv
                )
                if has_za:
                    cza0, cza1 = zx, zy
                d0, d1, d2, a00, a01, a02, a11, a12, a22 = _tilt_update(p00, p01, p02, p11, p12, p22, zx, zy, r)
            else:
                flags |= _F_ACC_INV
                _acc_carry(x, dw, dx, dy, dz)
            if acc_disturbed:
                flags |= _F_ACC_D
            # ---- 5. magnetometer (eq. 4.19–4.21): reference gate and evidence, heading update, on m − b_m
            heading_from_mag = False
            m_use = False
            cmx, cmy, cmz = 0.0, 0.0, 0.0
            if mag_ok:
                cmx, cmy, cmz = mx - x[ROW.bm], my - x[ROW.bm + 1], mz - x[ROW.bm + 2]
                m_use = math.sqrt(cmx * cmx + cmy * cmy + cmz * cmz) >= pv[_PI.mag_min_norm]
            if m_use:
                x[ROW.mag_seen] = 1.0
                n = math.sqrt(cmx * cmx + cmy * cmy + cmz * cmz)
                mux, muy, muz = cmx / n, cmy / n, cmz / n
                if pv[_PI.ekf1_mode] > 0.5:
                    d0, d1, d2, a00, a01, a02, a11, a12, a22, czm = _field_update_3d_step(
                        x, qw, qx, qy, qz, mux, muy, muz, d0, d1, d2, a00, a01, a02, a11, a12, a22, dt_m, pv
                    )
                    has_zm = True
                    heading_from_mag = True
                else:
                    residual, incl_change, dip, a_slow = _mag_evidence_step(
                        x, dt_m, dt_nom, dw, dx, dy, dz, mux, muy, muz, n, upx, upy, upz, sin_innov_thr, blend, pv
                    )
                    use, ref_reset, mdens, mag_disturbed = _mag_gate_step(
                        x, dt_m, dt_nom, mux, muy, muz, n, aux, auy, auz, acc_ok, upx, upy, upz, residual,
                        incl_change, dip, a_slow, omega_norm, converged, blend, pv,
                    )  # fmt: skip
                    if mag_disturbed:
                        flags |= _F_MAG_D
                    if use:
                        zm, hx, hy, h2 = _heading_residual_step(x, qw, qx, qy, qz, mux, muy, muz, ref_reset, pv)
                        if ref_reset:
                            flags |= _F_RESET
                        has_zm, czm = True, zm
                        if h2 > 1e-2:
                            d0, d1, d2, a00, a01, a02, a11, a12, a22 = _heading_update(
                                d0, d1, d2, a00, a01, a02, a11, a12, a22, hx, hy, zm, mdens / (dt_m * h2)
                            )
                            heading_from_mag = True
            else:
                flags |= _F_MAG_INV
                _mag_carry(x, dw, dx, dy, dz, long_absent)
            if not heading_from_mag:
                flags |= _F_GYRO_ONLY
            # ---- 6. apply the fused correction and renormalise; initial convergence
            qw, qx, qy, qz = _apply_step(x, qw, qx, qy, qz, d0, d1, d2, a00, a01, a02, a11, a12, a22)
            _convergence_step(x, dt, dt_m, dt_nom, converged, has_za, cza0, cza1, has_zm, czm, blend, pv)
            if x[ROW.converged] < 0.5:
                flags |= _F_CONV
            _motion_bias_step(x, qw, qx, qy, qz, d0, d1, quasi_static, pv)
            # ---- 7. online calibration (eq. 4.18)
            _acc_calib_update(x, dt, quasi_static, acc_disturbed, qw, qx, qy, qz, tilt_var, pv)
            if pv[_PI.mag_calib] > 0.5:
                _mag_calib_update(
                    x, dt, dt_m, mx, my, mz, mag_ok, long_absent, dw, dx, dy, dz, tan_half, tan_quarter, pv
                )
            # ---- outputs
            _output_state(x, t, s, out_q, out_P, out_b)
            if windowed:
                x[ROW.win_flags] = flags & _F_STATE
                flags = sample_flags | (flags & (_F_STATE | _F_RESET))
            out_flags[t, s] = flags


def _check_packed(X, t_prev, pv, S: int) -> None:
    """The kernel reads X, t_prev and pv unchecked (``_ptr``, ``_as_tuple``): X must be C-contiguous
    float64 [S, N_ROWS], t_prev int64 [S], pv float64 [n params], S the data's sensors; else a
    ValueError that says so."""
    if not (isinstance(X, np.ndarray) and X.dtype == np.float64 and X.ndim == 2 and X.flags.c_contiguous):
        raise ValueError(
            "fusion: the packed state X must be a C-contiguous float64 [S, N_ROWS] array (Ekf2State.pack())"
        )
    if X.shape != (S, N_ROWS):
        raise ValueError(f"fusion: the packed state X is {X.shape}, the data needs ({S}, {N_ROWS})")
    ok = isinstance(t_prev, np.ndarray) and t_prev.dtype == np.int64 and t_prev.shape == (X.shape[0],)
    if not (ok and t_prev.flags.c_contiguous):
        raise ValueError("fusion: t_prev must be a C-contiguous int64 array with one time stamp per row of X")
    if not (isinstance(pv, np.ndarray) and pv.dtype == np.float64 and pv.shape == (_N_PARAMS,)):
        raise ValueError(f"fusion: the params vector must be float64 [{_N_PARAMS}] (params_array(params))")


def _run_packed(X, t_prev, gyr, acc, mag, t_ns, pv) -> dict[str, np.ndarray]:
    """Run the compiled block on packed X [S, N_ROWS] and t_prev [S] int64 (both in place);
    gyr/acc/mag [T, S, 3] C-contiguous float64, t_ns [T, S] C-contiguous int64 or None."""
    T, S = gyr.shape[:2]
    _check_packed(X, t_prev, pv, S)
    has_time = t_ns is not None
    tt = t_ns if has_time else np.zeros((1, S), dtype=np.int64)
    out_q = np.empty((T, S, 4))
    out_P = np.empty((T, S, 9))
    out_b = np.empty((T, S, 3))
    out_flags = np.empty((T, S), dtype=np.uint16)
    _run_block(X, t_prev, gyr, acc, mag, tt, has_time, pv, out_q, out_P, out_b, out_flags)
    return {
        "q_world_from_sensor": out_q,
        "cov": out_P.reshape(T, S, 3, 3),
        "gyro_bias": out_b,
        "flags": out_flags,
    }


def step_packed(
    X: np.ndarray,
    t_prev_ns: np.ndarray,
    gyr: np.ndarray,
    acc: np.ndarray,
    mag: np.ndarray,
    t_ns: np.ndarray | None = None,
    params: Ekf2Params = DEFAULT,
    params_vector: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Run a block on an already packed state, in place (for services that keep X between ticks).

    X: [S, N_ROWS] float64, ``Ekf2State.pack()`` layout, updated in place; t_prev_ns: [S] int64,
    updated in place; gyr/acc/mag: [T, S, 3] C-contiguous float64; t_ns: [T, S] int64 or None;
    params_vector: ``params_array(params)`` precomputed (optional). Returns the outputs of
    :func:`run_block`. A sample whose time does not advance changes nothing (use it to pad ragged
    blocks: its output repeats the previous one and is flagged TIME_BACKWARDS).
    """
    tt = None if t_ns is None else np.ascontiguousarray(t_ns, dtype=np.int64)
    pv = params_array(params) if params_vector is None else params_vector
    return _run_packed(X, t_prev_ns, gyr, acc, mag, tt, pv)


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
    g = np.ascontiguousarray(gyr)
    a = np.ascontiguousarray(acc, dtype=np.float64)
    m = np.ascontiguousarray(mag, dtype=np.float64)
    tt = None
    if t_ns is not None:
        tt = np.asarray(t_ns, dtype=np.int64)
        tt = np.ascontiguousarray(np.broadcast_to(tt[:, None] if tt.ndim == 1 else tt, (T, S)))
    X = state.pack()
    t_prev = state.t_prev_ns.copy()
    outputs = _run_packed(X, t_prev, g, a, m, tt, params_array(params))
    return Ekf2State.unpack(X, t_prev), outputs
