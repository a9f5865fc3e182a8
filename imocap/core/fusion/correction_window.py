"""Throughput mode: correct once per window of k samples, integrate the gyroscope at every one.

With ``correction_rate_hz`` > 0 each sensor's samples are grouped in windows of
``k = round(rate / correction_rate_hz)`` (state.window_samples). Every sample turns the window's
rotation ``Δq ← Δq ⊗ exp((ω − b_g) dt)`` (eq. 4.8 at the sample rate, so fast motion loses
nothing to coning) and adds its accelerometer and field readings, turned into the window's first
frame; the last sample of the window closes it: the filter then runs its correction once on the
window as one sample — the rotation Δq, the mean raw rate (for the quasi-static detector and the
bias interval's ∫ω dt), and the mean accelerometer and field readings turned into the window's
last frame — with dt the window's length. Samples inside a window get the last correction carried
by the window's rotation, ``q ⊗ Δq``, its covariance grown by the window's process noise so far,
and the flags of the last correction (plus their own input flags).

The accelerometer and magnetometer offsets (online calibration) are fixed in the sensor frame, so
they are taken off before a reading is turned and put back after: a hard iron turned with the
field would be smeared over the window (on BROAD's attached-magnet trial, 1.36° with the offsets
taken off against 2.44° without, at commit 7d47d8b).

This is the readable reference; ekf2.py does the same in ``_window_add`` / ``_window_close``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from imocap.core import rotations as rot
from imocap.core.fusion.params import Ekf2Params
from imocap.core.fusion.process_noise import process_variance


@dataclass
class WindowSample:
    """A closed window as one sample: dt s, mean raw rate [3] rad/s, acc [3] m/s² and field [3] µT
    (None if no valid reading) in the last frame, rotation dq [4] over it, mean |ω − b| rad/s, process
    variance rad²."""

    dt: float
    gyr: np.ndarray
    acc: np.ndarray | None
    mag: np.ndarray | None
    dq: np.ndarray
    omega_norm: float
    qvar: float


@dataclass
class CorrectionWindow:
    """The open window of one sensor (sums since its first sample)."""

    n: int = 0  # samples
    dt: float = 0.0  # s
    dq: np.ndarray = field(default_factory=rot.identity)  # q_first_from_now, bias-corrected
    g_int: np.ndarray = field(default_factory=lambda: np.zeros(3))  # rad, ∫ raw ω dt
    w_int: float = 0.0  # rad, ∫ |ω − b| dt
    acc_sum: np.ndarray = field(default_factory=lambda: np.zeros(3))  # m/s², first frame, offset off
    acc_n: int = 0
    mag_sum: np.ndarray = field(default_factory=lambda: np.zeros(3))  # µT, first frame, offset off
    mag_n: int = 0
    qvar: float = 0.0  # rad²

    def add(
        self,
        gyr: np.ndarray,
        omega: np.ndarray,
        acc: np.ndarray | None,
        mag: np.ndarray | None,
        dt: float,
        extra_var: float,
        acc_offset: np.ndarray,
        mag_offset: np.ndarray,
        p: Ekf2Params,
    ) -> None:
        """One sample: raw (held) rate gyr and bias-corrected integrated rate omega [3] rad/s; acc,
        mag (None: invalid); extra_var rad² (held gyro, gap); the online-calibration offsets."""
        on = float(np.linalg.norm(omega))
        self.dq = rot.mul(self.dq, rot.from_rotvec(omega * dt))
        self.g_int = self.g_int + gyr * dt
        self.w_int += on * dt
        self.qvar += process_variance(on, dt, p) + extra_var
        if acc is not None:
            self.acc_sum = self.acc_sum + rot.rotate(self.dq, acc - acc_offset)
            self.acc_n += 1
        if mag is not None:
            self.mag_sum = self.mag_sum + rot.rotate(self.dq, mag - mag_offset)
            self.mag_n += 1
        self.n += 1
        self.dt += dt

    def carry(self, q: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Orientation [4] and covariance [3, 3] of a sample inside the window, from the last correction's."""
        return rot.mul(q, self.dq), P + np.eye(3) * self.qvar

    def close(self, dt_nominal: float, acc_offset: np.ndarray, mag_offset: np.ndarray) -> WindowSample:
        """The window as one sample (dt snaps to dt_nominal within 1e-6); the window starts again."""
        dq = rot.normalize(self.dq)
        back = rot.conj(dq)
        acc = rot.rotate(back, self.acc_sum / self.acc_n) + acc_offset if self.acc_n else None
        mag = rot.rotate(back, self.mag_sum / self.mag_n) + mag_offset if self.mag_n else None
        dt = dt_nominal if abs(self.dt / dt_nominal - 1.0) < 1e-6 else self.dt
        out = WindowSample(dt, self.g_int / self.dt, acc, mag, dq, self.w_int / self.dt, self.qvar)
        self.__init__()
        return out
