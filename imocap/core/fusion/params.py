"""Parameters of the fusion filters: one frozen dataclass per filter, every field with unit and default.

One default parameter set serves all data. How each default was chosen is written beside it
and in docs/fusion.md: noise densities come from the rest phases of real IMU recordings
(BROAD, myon aktos-t, 285.7 Hz), thresholds from the physics of the disturbance they detect,
time constants from the trade-off they set. None was grid-searched on benchmark scores.

Covariances of measurements are written as *densities* (unit² · s): the per-sample variance is
``density / dt``. With white noise this is exact; for slowly varying disturbances (body
acceleration, indoor field distortion) it keeps the filter's time constants the same at any
sample rate, which the thesis' per-sample variances (eq. 4.10–4.21) do not.

The thesis gives the form of every adaptive covariance, ``variance + scale·max(e − threshold, 0)``,
but no values ("for proprietary reasons", §4.5.4); the values below are ours.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

import numpy as np


def _check_fields(params) -> None:
    """Every field of a params dataclass holds a value of its type (a finite number, an int, a bool).

    Raises ValueError naming the field, so a wrong parameter file fails with one line, not deep
    in the compiled filter."""
    for f in fields(params):
        v = getattr(params, f.name)
        kind = str(f.type)
        if kind == "bool":
            ok = isinstance(v, (bool, np.bool_))
        elif kind == "int":
            ok = isinstance(v, (int, np.integer)) and not isinstance(v, bool)
        else:
            ok = isinstance(v, (int, float, np.number)) and not isinstance(v, bool) and math.isfinite(v)
        if not ok:
            want = {"bool": "true or false", "int": "a whole number"}.get(kind, "a finite number")
            raise ValueError(f"fusion params: {f.name} must be {want} (got {v!r})")


@dataclass(frozen=True)
class Ekf2Params:
    """EKF#2 (thesis §4.5.3–4.5.4) with the gaps filled; see docs/fusion.md for each choice."""

    ekf1_mode: bool = False  # internal: run the EKF#1 baseline path (build it with Ekf1Params().to_ekf2())

    # --- input checks -------------------------------------------------------------------------
    gyr_range: float = 34.9  # rad/s; |axis| at or above 0.99·range is saturated (2000 °/s MEMS range)
    acc_range: float = 156.9  # m/s²; |axis| at or above 0.99·range is saturated (±16 g)
    mag_range: float = 1200.0  # µT; |axis| at or above 0.99·range is saturated (MPU-9150 ±1200 µT)
    acc_min_norm: float = 1.0  # m/s²; below this the gravity direction is meaningless (free fall, zeros)
    mag_min_norm: float = 5.0  # µT; below this the field direction is meaningless (Earth's field ≥ 22 µT)
    mag_absent_s: float = 0.5  # s; a field absent (NaN, e.g. a slower magnetometer) this long restarts its windows
    gap_factor: float = 2.0  # a sample period longer than gap_factor nominal periods is a gap
    rate_tolerance: float = 0.2  # relative deviation of the period from nominal flagged as a rate change
    gap_rate_sigma: float = 1.0  # rad/s; rate uncertainty over a gap or held (invalid) gyro sample

    # --- sensor noise (from the rest phases of BROAD: per-sample std × √dt) ------------------
    gyro_noise: float = 1.1e-4  # rad/s/√Hz; white rate noise density (rest std 1.8e-3 rad/s at 285.7 Hz)
    acc_noise: float = 3.0e-3  # m/s²/√Hz; white noise density (rest std ≈ 0.05 m/s²)
    mag_noise: float = 0.042  # µT/√Hz; white noise density (rest std ≈ 0.7 µT)
    gravity: float = 9.81  # m/s²; initial gravity magnitude; refined in quasi-static spans (thesis' g_avg)
    gravity_tau: float = 30.0  # s; the gravity magnitude follows the quasi-static accelerometer norm this slowly

    # --- initialisation -------------------------------------------------------------------------
    init_sigma: float = 1.0  # rad; 1-σ of the initial orientation error (state starts at identity)
    converge_sigma: float = 0.035  # rad (2°); converged once the low-passed tilt and heading residuals are below this
    converge_s: float = 0.25  # s; time constant of that low-pass (converged at the earliest after 2×)
    converge_max_s: float = 5.0  # s; give up converging after this long (e.g. started in motion)
    converge_floor: float = 0.2  # rad; while converging the prediction's σ is kept at least this (high gain)
    mag_init_s: float = 1.0  # s; the reference field's norm and dip are averaged over this first span

    # --- prediction, eq. 4.8 ---------------------------------------------------------------------
    rate_average: bool = False  # True: integrate ½(ω_k + ω_{k−1}) − b (thesis eq. 4.8); False: ω_k − b (no lag)
    # Hz; throughput mode: the corrections (accelerometer, field, bias, calibration) run once per
    # window of round(rate / this) samples on the window pre-integrated (gyro rotation; accelerometer
    # and field averaged in the window's last frame); the gyro is integrated at every sample.
    # 0 (default): every sample. See docs/fusion.md, "Speed", for what it costs and gains.
    correction_rate_hz: float = 0.0

    # --- process noise, eq. 4.10: Q = dt·(q_variance + q_scale·max(|ω̄| − q_threshold, 0)) --------
    q_variance: float = 2.0e-6  # rad²/s; gyro noise (1.2e-8) plus residual bias error (~2.5e-4 rad/s over ~30 s)
    q_scale: float = 1.0e-6  # rad²/s per rad/s; scale-factor/misalignment error growing with |ω| (3 rad/s: ×2.5)
    q_threshold: float = 0.1  # rad/s; rate below which only the baseline variance applies

    # --- accelerometer, eq. 4.12 (converging) / 4.13 (after): R = (variance + scale·excess)/dt ----
    acc_linear_residual: bool = True  # after convergence: residual of a (linear) vs of a/|a| (eq. 4.11 as written)
    acc_prefilter_tau: float = 1.0  # s; gyro-carried low-pass of the specific force before the update (0: off)
    acc_variance: float = 1.8e-5  # rad²·s; floor → tilt time constant √(acc_variance/q_variance) = 3 s at rest
    acc_scale: float = 1.0e-5  # rad²·s per rad of low-passed innovation beyond threshold (×1.6 at 1 rad excess)
    acc_threshold: float = 0.3  # rad; low-passed innovation below which R stays at its floor (≈3 m/s² lateral)
    acc_threshold_sigmas: float = 3.0  # the threshold widens by this many predicted tilt σ (no lock-out)
    acc_norm_scale: float = 5.0e-4  # rad²·s per m/s² of | |a| − g | beyond acc_norm_threshold (eq. 4.12)
    acc_norm_threshold: float = 0.5  # m/s²; eq. 4.12 threshold on the norm deviation while converging

    # --- magnetometer latency ---------------------------------------------------------------------
    mag_delay: float = 0.0  # s; prior of the field's lag behind the gyro (readings are turned forward by ω·lag)
    mag_delay_estimate: bool = True  # estimate the lag online (mag_latency.py); BROAD's sensor: 14–16 ms
    mag_delay_sigma: float = 0.01  # s; prior 1-σ of the lag
    mag_delay_max: float = 0.05  # s; the estimate is kept within [0, this]
    mag_delay_tau: float = 300.0  # s; memory of the lag estimator
    mag_delay_span: float = 0.1  # s; the estimator compares field samples this far apart

    # --- magnetometer heading: R = (variance + scale·excess)/(dt·h²), h = horizontal fraction ------
    mag_heading_only: bool = False  # True: H = [0, 0, 1]; False: exact H, a tilt error about north shifts the heading
    mag_variance: float = 2.5e-5  # rad²·s (unit field direction); heading time constant ≈ 10 s at dip 69°
    mag_mu: float = 1.5  # rad/s; μ of eq. 4.20/4.21: below, the 4.19 prediction residual; above, inclination
    mag_innov_scale: float = 0.05  # rad²·s per rad of 4.19 residual beyond mag_innov_threshold (eq. 4.20)
    mag_innov_threshold: float = 0.03  # rad; 4.19 residual angle allowed before R grows
    mag_incl_scale: float = 0.05  # rad²·s per rad of inclination change beyond mag_incl_threshold (eq. 4.21)
    mag_incl_threshold: float = 0.02  # rad; inclination change allowed before R grows
    mag_fast_tau: float = 0.05  # s; smoothing of the field for the 4.19/4.21 tests (noise 0.9° → 0.3°)
    mag_slow_tau: float = 1.0  # s; gyro-propagated "previous field" of eq. 4.19 (memory of the test)

    # --- magnetic reference (our addition: the thesis leaves heading consistency open) ----------
    mag_norm_gate: float = 0.06  # relative norm deviation from the reference that rejects the field
    mag_dip_gate: float = 0.105  # rad (6°); dip deviation from the reference that rejects the field
    mag_ref_tau: float = 30.0  # s; the reference norm/dip follow an undisturbed field with this lag
    mag_max_reject_s: float = 60.0  # s; after this long rejected, a stable new field may become reference
    mag_new_field_s: float = 10.0  # s; a new field must be stable and gyro-consistent this long
    mag_confirm_s: float = 1.0  # s of field accepted while converged after which the initial reference is trusted
    mag_reseat_s: float = 2.0  # s; before that, a stable field the gate rejects re-seats the reference's norm and dip

    # --- node-side quasi-static detection and gyro bias, eq. 4.5–4.7 ------------------------------
    qs_tau: float = 0.25  # s; low-pass of the detector (mean and deviation of gyro and acc)
    qs_gyr_dev: float = 0.015  # rad/s; gyro deviation (RMS of 3 axes) below which steady (noise alone: 0.003)
    qs_acc_dev: float = 0.15  # m/s²; accelerometer deviation below which steady (noise alone: 0.09)
    qs_rate: float = 0.02  # rad/s; bias-corrected mean rate must be below this (slow turns are motion)
    # …plus this many 1-σ of the bias estimate: a switch-on bias beyond qs_rate is not motion (issue 14, 5b);
    # 0: the mean-rate test of the thesis' detector as it was
    qs_rate_sigmas: float = 3.0
    qs_min_s: float = 0.5  # s; steady this long before the interval counts as quasi-static
    bias_vec_tau: float = 0.1  # s; low-pass of gravity and field directions used by eq. 4.6/4.7
    bias_update_s: float = 0.5  # s; the small EKF re-solves the interval this often
    bias_end_guard_s: float = 0.5  # s; a re-solve this near an interval's end is undone (motion is seen ~2·qs_tau late)
    bias_sigma_init: float = 0.02  # rad/s; 1-σ of the initial gyro bias (after offline calibration)
    bias_random_walk: float = 1.0e-5  # rad/s/√s; bias instability (σ grows 6e-4 rad/s per hour)
    qs_angle_sigma: float = 0.005  # rad; net turn a still sensor may make over a quasi-static interval (0.3°)
    bias_mag_norm_tol: float = 0.03  # relative field-norm change over the interval above which mag is unused
    # s; gyro bias during motion (VQF does it, the thesis does not): outside quasi-static intervals, once
    # converged, the bias takes the tilt correction's rate back with this time constant (gyro_bias.py,
    # motion_bias_step). 0 (default): the bias is never changed during motion, as in the thesis
    bias_motion_tau: float = 0.0

    # --- online calibration, eq. 4.18 (recursive Gauss–Newton on the innovation loss) ----------
    acc_calib: bool = True  # estimate the accelerometer bias in quasi-static intervals
    acc_bias_sigma: float = 0.1  # m/s²; prior 1-σ of the residual accelerometer bias
    acc_bias_forget_s: float = 600.0  # s; memory of the accelerometer bias estimator
    acc_calib_interval_s: float = 0.5  # s; one Gauss–Newton step per this much quasi-static time
    # weight of the residual across gravity (the tilt innovation) in that step: 1 as eq. 4.18 weights it;
    # in one still pose it cannot tell a bias from a tilt error, and moved the vertical 1-3° while standing
    acc_calib_across: float = 1.0
    mag_calib: bool = True  # estimate the magnetometer bias (hard iron) from the 4.19 residual
    mag_bias_sigma: float = 20.0  # µT; prior 1-σ of the hard-iron offset (magnets fixed near the sensor)
    mag_bias_forget_s: float = 20.0  # s; memory of the estimator (tracks a magnet attached or removed)
    mag_bias_angle: float = 0.25  # rad; turn between two field samples compared by one Gauss–Newton step
    mag_bias_max_s: float = 1.0  # s; longest span between compared samples (gyro drift stays small)
    mag_bias_field_var: float = 1.0  # µT²; change of the world field between compared samples (indoor gradients)
    mag_bias_huber: float = 3.0  # residuals beyond this many σ get Huber weights (outlier fields)
    mag_bias_reset_count: int = 3  # this many outlier steps in a row mean the offset changed: forget the past
    mag_bias_apply_sigma: float = 1.5  # µT; applied in the directions where its 1-σ is well below this
    mag_bias_apply_sigmas: float = 3.0  # …and it differs from the applied offset by this many σ
    mag_bias_min_change: float = 3.0  # µT; …and by at least this much (calibration residuals are ≲1–2 µT)

    def __post_init__(self) -> None:
        _check_fields(self)
        if self.correction_rate_hz < 0.0:
            raise ValueError(
                f"fusion params: correction_rate_hz must be ≥ 0 Hz (0: every sample), got {self.correction_rate_hz}"
            )

    def replace(self, **changes) -> Ekf2Params:
        """A copy with some fields changed (the dataclass is frozen)."""
        return replace(self, **changes)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> Ekf2Params:
        known = {f.name for f in fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"fusion params: unknown field(s) {sorted(unknown)}; known: {sorted(known)}")
        return cls(**d)


@dataclass(frozen=True)
class Ekf1Params:
    """EKF#1, the thesis' baseline (§4.5.4): constant covariances, magnetic reference reset every step.

    It shares EKF#2's code path with the thesis' baseline choices (``to_ekf2``): constant Q and R,
    the unit-vector accelerometer residual of eq. 4.11 on every sample, a full 3-D field update
    against ``m_n = [0, √(m_x² + m_y²), m_z]`` recomputed every step from the previous field turned
    into the world frame, the averaged rate of eq. 4.8, the node-side gyro bias of §4.5.3, and
    nothing else (no gating, prefilter, latency compensation or online calibration).
    """

    q_variance: float = 2.0e-6  # rad²/s; constant process noise (EKF#2's floor)
    acc_variance: float = 1.8e-5  # rad²·s; constant accelerometer direction noise density (EKF#2's floor)
    mag_variance: float = 2.5e-5  # rad²·s; constant field direction noise density, per axis
    init_sigma: float = 1.0  # rad

    def __post_init__(self) -> None:
        _check_fields(self)

    def replace(self, **changes) -> Ekf1Params:
        return replace(self, **changes)

    def to_ekf2(self) -> Ekf2Params:
        """The equivalent Ekf2Params with ``ekf1_mode`` set (what the shared code runs)."""
        return Ekf2Params(
            ekf1_mode=True,
            rate_average=True,
            q_variance=self.q_variance,
            q_scale=0.0,
            acc_variance=self.acc_variance,
            acc_scale=0.0,
            acc_norm_scale=0.0,
            acc_prefilter_tau=0.0,
            mag_variance=self.mag_variance,
            mag_delay=0.0,
            mag_delay_estimate=False,
            init_sigma=self.init_sigma,
            acc_calib=False,
            mag_calib=False,
        )


DEFAULT = Ekf2Params()


def params_array(p: Ekf2Params) -> np.ndarray:
    """All Ekf2Params fields as one float64 vector in field order (for the compiled fast path)."""
    return np.array([float(getattr(p, f.name)) for f in fields(p)], dtype=np.float64)


def param_index() -> dict[str, int]:
    """Position of each Ekf2Params field in :func:`params_array`."""
    return {f.name: i for i, f in enumerate(fields(Ekf2Params))}
