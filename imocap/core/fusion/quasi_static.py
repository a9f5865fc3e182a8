"""Quasi-static detection on the sensor node (thesis §4.5.3, the "detection window" of [132]).

A recursive window: exponential low-passes (time constant ``qs_tau``) of the gyroscope and the
accelerometer and of their squared deviations from those means. The sensor is *steady* when the
gyroscope and accelerometer deviations (RMS) are below ``qs_gyr_dev`` and ``qs_acc_dev`` and the
bias-corrected mean rate is below ``qs_rate``; it is *quasi-static* once it has been steady for
``qs_min_s``. The mean-rate test is needed because a slow, steady turn has small deviations yet
is motion; the thesis' point that quasi-static is not "rate zero" (body-worn sensors sway) is kept
by the bias estimator, which measures the residual turn (gyro_bias.py).

The mean-rate test allows for what the bias estimate does not yet know: its limit is
``qs_rate + qs_rate_sigmas·σ_b`` with σ_b the largest 1-σ of the bias estimate
(:func:`mean_rate_limit`). At switch-on σ_b is ``bias_sigma_init`` (0.02 rad/s), so a sensor whose gyro
bias is 0.05 rad/s is still seen at rest and its bias is learnt; once it is learnt σ_b is ~1e-3
rad/s and the limit is back at ``qs_rate``. Without it (``qs_rate_sigmas`` = 0) a switch-on bias
beyond ``qs_rate`` was never seen at rest and so never learnt: on a real nine-sensor recording 4 of 9
sensors, 0.024–0.034 rad/s, ended 11 s of standing 3.7–6.1° off the vertical (issue 14, 5b).

The thresholds are tight — about twice what sensor noise alone gives at rest — because what
the bias EKF measures the turn with, the gravity direction, is itself moved by body acceleration:
0.15 m/s² sideways is 0.9°, as large as the turns it measures. With looser thresholds (0.03 rad/s,
0.3 m/s²) a swaying arm's pendulum acceleration was read as a turn and put 8 mrad/s errors into the
bias on synthetic standing (docs/fusion.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from imocap.core.fusion.params import Ekf2Params


def mean_rate_limit(p: Ekf2Params, bias_var_max: float) -> float:
    """rad/s: the largest bias-corrected mean rate of a steady sensor, given the largest diagonal
    element bias_var_max ((rad/s)²) of the bias estimate's covariance (mirrored in the fast path)."""
    return p.qs_rate + p.qs_rate_sigmas * math.sqrt(bias_var_max)


@dataclass
class QuasiStaticDetector:
    """State of the detector for one sensor; call :meth:`update` once per sample."""

    gyr_mean: np.ndarray = field(default_factory=lambda: np.zeros(3))  # rad/s
    acc_mean: np.ndarray = field(default_factory=lambda: np.zeros(3))  # m/s²
    gyr_dev2: float = 1.0  # (rad/s)², low-passed squared deviation (starts high: not steady)
    acc_dev2: float = 1.0  # (m/s²)²
    steady_time: float = 0.0  # s
    started: bool = False

    def reset(self) -> None:
        """Forget the window (after a gap or invalid input)."""
        self.started = False
        self.steady_time = 0.0
        self.gyr_dev2 = 1.0
        self.acc_dev2 = 1.0

    def update(
        self, gyr: np.ndarray, acc: np.ndarray, gyr_bias: np.ndarray, dt: float, p: Ekf2Params, bias_var_max: float
    ) -> bool:
        """Feed one valid sample (gyr rad/s [3], acc m/s² [3], current bias [3] rad/s and the largest
        diagonal element of its covariance, (rad/s)², dt s); True if quasi-static."""
        if not self.started:  # deviations start at twice their thresholds: "not yet known to be steady"
            self.gyr_mean = np.array(gyr, dtype=float)
            self.acc_mean = np.array(acc, dtype=float)
            self.gyr_dev2 = 4.0 * p.qs_gyr_dev**2
            self.acc_dev2 = 4.0 * p.qs_acc_dev**2
            self.started = True
        alpha = 1.0 - np.exp(-dt / p.qs_tau)
        self.gyr_mean = self.gyr_mean + alpha * (gyr - self.gyr_mean)
        self.acc_mean = self.acc_mean + alpha * (acc - self.acc_mean)
        self.gyr_dev2 += alpha * (float(np.sum((gyr - self.gyr_mean) ** 2)) - self.gyr_dev2)
        self.acc_dev2 += alpha * (float(np.sum((acc - self.acc_mean) ** 2)) - self.acc_dev2)
        steady = (
            self.gyr_dev2 < p.qs_gyr_dev**2
            and self.acc_dev2 < p.qs_acc_dev**2
            and float(np.linalg.norm(self.gyr_mean - gyr_bias)) < mean_rate_limit(p, bias_var_max)
        )
        self.steady_time = self.steady_time + dt if steady else 0.0
        return self.steady_time >= p.qs_min_s
