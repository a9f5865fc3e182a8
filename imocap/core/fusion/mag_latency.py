"""Online estimate of the magnetometer's lag behind the gyroscope (our addition; the thesis has none).

Many magnetometers sample later than the gyroscope or filter more (BROAD's myon aktos-t: its field
lags the gyro and the optical truth by 4–5 samples at 285.7 Hz, 14–16 ms, in every trial; a
synthetic sensor: not at all). At 5 rad/s a 15 ms lag turns the measured heading by 4°, so the
reading is turned forward by the rotation over the lag, ``m ← exp(−ω L)·m`` (mag_update), and L
is estimated from the data rather than configured per sensor.

A world-fixed field read at two instants a span apart (``mag_delay_span``) satisfies
m_now = R_Δᵀ m_anchor, with R_Δ the gyro's rotation over the span. If the readings lag by L, they
belong to the span shifted by L, whose rotation differs (to first order) by L (ω_now − ω_anchor):
``e = m_now − R_Δᵀ m_anchor ≈ L (ω_now − ω_anchor) × m_now = L u``. L is the least-squares slope
of e on u — a recursive Bayesian regression with prior N(``mag_delay``, ``mag_delay_sigma``²),
memory ``mag_delay_tau``, kept within [0, ``mag_delay_max``]. Consecutive samples are too close:
the field noise (1 µT) buries a signal of L|Δω||m| ≈ 0.02 µT; over 0.1 s the rate changes ~100×
more while the noise stays the same. The field has the current hard-iron estimate removed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from imocap.core import rotations as rot
from imocap.core.fusion.params import Ekf2Params


@dataclass
class MagLatency:
    """Per-sensor lag estimate (s) and its regression sums."""

    lag: float = 0.0
    num: float = 0.0
    den: float = 0.0
    anchor_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    anchor_w: np.ndarray = field(default_factory=lambda: np.zeros(3))
    anchor_q: np.ndarray = field(default_factory=lambda: rot.identity())  # q_anchor_from_now
    anchor_t: float = 0.0
    ok: bool = False

    @classmethod
    def create(cls, p: Ekf2Params) -> MagLatency:
        return cls(lag=p.mag_delay)

    def update(
        self,
        mag_c: np.ndarray | None,
        omega: np.ndarray,
        q_delta: np.ndarray,
        dt: float,
        p: Ekf2Params,
        long_absent: bool = True,
        mag_dt: float | None = None,
    ) -> float:
        """mag_c: [3] µT bias-corrected reading (not yet turned forward) or None; omega: [3] rad/s
        bias-corrected rate; q_delta: [4] the step's rotation; dt: s; long_absent: the field has been
        missing longer than ``mag_absent_s``; mag_dt: s since the previous field sample (None: dt).
        Returns the lag (s) to use. A short absence (a slower magnetometer) keeps turning the anchor."""
        if not p.mag_delay_estimate:
            return p.mag_delay
        if mag_c is None:
            if long_absent:
                self.ok = False
            elif self.ok:
                self.anchor_q = rot.normalize(rot.mul(self.anchor_q, q_delta))
                self.anchor_t += dt
            return self.lag
        if self.ok:
            self.anchor_q = rot.normalize(rot.mul(self.anchor_q, q_delta))
            self.anchor_t += dt
            if self.anchor_t < p.mag_delay_span:
                return self.lag
            e = mag_c - rot.rotate(rot.conj(self.anchor_q), self.anchor_m)
            u = np.cross(omega - self.anchor_w, mag_c)
            f = np.exp(-self.anchor_t / p.mag_delay_tau)
            self.num = f * self.num + float(e @ u)
            self.den = f * self.den + float(u @ u)
            dt_m = dt if mag_dt is None else mag_dt  # s, the period one field sample stands for
            den0 = 2.0 * p.mag_noise**2 / dt_m / p.mag_delay_sigma**2  # prior, in the units of den
            lag = (self.num + p.mag_delay * den0) / (self.den + den0)
            self.lag = min(max(lag, 0.0), p.mag_delay_max)
        self.anchor_m, self.anchor_w, self.anchor_q = mag_c.copy(), omega.copy(), rot.identity()
        self.anchor_t, self.ok = 0.0, True
        return self.lag
