"""Adaptive measurement covariances of EKF#2, thesis eq. 4.12, 4.13, 4.20 and 4.21.

All four share one form, ``variance + scale · max(e − threshold, 0)``: the covariance stays at
its floor while the evidence e that the measurement is disturbed is small, and grows linearly
beyond a threshold, so a disturbed reading is weighted down softly rather than switched off.
Here every variance is a density (rad²·s); the per-sample variance is ``density / dt`` (see
params.py). What e is differs per equation:

- 4.12 (accelerometer, while converging): e = | |a| − g | in m/s²;
- 4.13 (accelerometer, after convergence): e = innovation between measured and predicted
  gravity (rad-equivalent, |a_⊥|/g), low-passed over the prefilter's time constant so that R
  changes smoothly (weighting single samples by their own innovation biases the average of body
  acceleration; see acc_update.AccPrefilter). The threshold is widened by
  ``acc_threshold_sigmas`` predicted tilt σ — our addition: after a long disturbance the
  predicted tilt may itself be off, and a fixed threshold would then reject every good reading
  forever (lock-out);
- 4.20 (magnetometer, |ω̄| ≤ μ): e = angle between the field and its prediction from the
  previous field rotated by the gyroscope (eq. 4.19);
- 4.21 (magnetometer, |ω̄| > μ): e = change of the field's inclination relative to gravity.
"""

from __future__ import annotations

import numpy as np

from imocap.core.fusion.params import Ekf2Params


def adaptive_variance(variance: float, scale: float, e: np.ndarray | float, threshold: float) -> np.ndarray:
    """``variance + scale · max(e − threshold, 0)`` (the common form of eq. 4.12–4.21)."""
    return variance + scale * np.maximum(np.asarray(e, dtype=float) - threshold, 0.0)


def acc_density_converging(acc_norm: np.ndarray | float, gravity: float, p: Ekf2Params) -> np.ndarray:
    """Eq. 4.12: accelerometer direction noise density (rad²·s) from the norm deviation |a| − g_avg."""
    e = np.abs(np.asarray(acc_norm, dtype=float) - gravity)
    return adaptive_variance(p.acc_variance, p.acc_norm_scale, e, p.acc_norm_threshold)


def acc_density(innovation_angle: np.ndarray | float, tilt_sigma: np.ndarray | float, p: Ekf2Params) -> np.ndarray:
    """Eq. 4.13: density (rad²·s) from the innovation angle (rad); threshold widened by the tilt σ (rad)."""
    threshold = p.acc_threshold + p.acc_threshold_sigmas * np.asarray(tilt_sigma, dtype=float)
    e = np.asarray(innovation_angle, dtype=float)
    return p.acc_variance + p.acc_scale * np.maximum(e - threshold, 0.0)


def mag_density(
    omega_norm: np.ndarray | float,
    prediction_residual: np.ndarray | float,
    inclination_change: np.ndarray | float,
    p: Ekf2Params,
) -> np.ndarray:
    """Eq. 4.20 (|ω̄| ≤ μ) or 4.21 (|ω̄| > μ): field direction noise density (rad²·s).

    omega_norm: rad/s; prediction_residual: rad, angle between the field and its 4.19 prediction;
    inclination_change: rad.
    """
    slow = adaptive_variance(p.mag_variance, p.mag_innov_scale, prediction_residual, p.mag_innov_threshold)
    fast = adaptive_variance(p.mag_variance, p.mag_incl_scale, inclination_change, p.mag_incl_threshold)
    return np.where(np.asarray(omega_norm) <= p.mag_mu, slow, fast)
