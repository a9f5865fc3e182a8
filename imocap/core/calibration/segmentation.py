"""Automatic segmentation of a board recording (thesis §3.6.1–3.6.2): rests, free falls, full turns.

All sensors are on one rigid board, so the board is at rest when every sensor is. A sample is *static*
when, for every sensor, over a window of ``window_s`` the raw gyro and accelerometer stay within
``gyr_dev``/``acc_dev`` of their window mean and the window-mean raw rate is below ``gyr_rate`` (a slow
constant-rate turn is not a rest). Runs of static samples of at least ``min_rest_s`` are *rests*; the
samples used for their averages are the rest shrunk by ``margin_s`` at both ends. Between two rests lies
one dynamic segment, classified as

- ``fall`` (protocol #2) when it holds a free-fall window: the board-median raw |acc| below ``fall_acc``
  for at least ``min_fall_s`` (trimmed by ``fall_trim_s`` at both ends);
- ``turns`` (protocol #1) when the raw gyro turns through more than ``min_turn_fraction`` × 2π and the
  magnetometers come back to their start (eq. 3.4) at least once: the ends of full turns are the minima of
  d(t) = Σ_sensors |m(t) − m₀| (m₀: the mean of the rest before), refined between samples by interpolating
  m − m₀ over the raw-gyro angle (:func:`_interpolated_minimum`); a set that stops with d
  still falling ends on a full turn when d is below ``turn_stop_depth`` × its maximum there, else its last
  turn is incomplete and not counted;
- ``transition`` (protocol #3, and the tips between faces of #1) otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d, uniform_filter1d


@dataclass(frozen=True)
class SegmentationParams:
    """Thresholds (units of the raw readings; see the module docstring)."""

    window_s: float = 0.2  # s, window of the static test
    gyr_dev: float = 0.03  # rad/s, largest deviation of the raw gyro from its window mean at rest
    acc_dev: float = 0.15  # m/s², same for the raw accelerometer
    gyr_rate: float = 0.1  # rad/s, largest window-mean raw rate at rest (above any gyro bias)
    min_rest_s: float = 0.8  # s, shortest rest
    margin_s: float = 0.3  # s, trimmed from each end of a rest before averaging
    fall_acc: float = 2.0  # m/s², board-median raw |acc| below this is free fall
    min_fall_s: float = 0.1  # s, shortest free fall
    fall_trim_s: float = 0.03  # s, trimmed from each end of a free-fall window
    min_turn_fraction: float = 0.9  # a 'turns' segment turns through more than this × 2π
    turn_min_depth: float = 0.15  # a full turn's minimum of d(t) is below this × max d over the segment
    turn_stop_depth: float = 0.02  # a turn set that stops with d below this × max d stopped on a full turn


@dataclass(frozen=True)
class Segment:
    """A piece of a board recording, samples [start, stop).

    kind: 'rest', 'fall', 'turns' or 'transition'; use: [start, stop) of the samples to average (rests: shrunk
    by the margin; falls: the trimmed free-fall window; else the whole segment); turn_ends: fractional sample
    indices (absolute) where each full turn of a 'turns' segment ends.
    """

    kind: str
    start: int
    stop: int
    use: tuple[int, int]
    turn_ends: tuple[float, ...] = ()


@dataclass
class Segmentation:
    """The segments of a recording in time order, alternating rest / dynamic (see the module docstring)."""

    segments: list[Segment] = field(default_factory=list)
    static: np.ndarray | None = None  # [T] bool, the per-sample static test

    def of_kind(self, kind: str) -> list[Segment]:
        return [s for s in self.segments if s.kind == kind]

    def neighbours(self, seg: Segment) -> tuple[Segment | None, Segment | None]:
        """The segments just before and after seg (the rests around a dynamic segment)."""
        i = self.segments.index(seg)
        before = self.segments[i - 1] if i > 0 else None
        after = self.segments[i + 1] if i + 1 < len(self.segments) else None
        return before, after

    def counts(self) -> dict[str, int]:
        return {k: len(self.of_kind(k)) for k in ("rest", "turns", "fall", "transition")}


def static_mask(acc: np.ndarray, gyr: np.ndarray, rate_hz: float, params: SegmentationParams) -> np.ndarray:
    """[T] bool: the board is at rest (see the module docstring). acc, gyr: [T, S, 3] raw (m/s², rad/s)."""
    w = max(3, int(round(params.window_s * rate_hz)))

    def within(x: np.ndarray, dev: float) -> np.ndarray:
        mean = uniform_filter1d(x, w, axis=0, mode="nearest")
        hi = maximum_filter1d(x, w, axis=0, mode="nearest") - mean
        lo = mean - minimum_filter1d(x, w, axis=0, mode="nearest")
        return np.all(np.maximum(hi, lo) < dev, axis=(1, 2))

    slow = np.all(np.linalg.norm(uniform_filter1d(gyr, w, axis=0, mode="nearest"), axis=-1) < params.gyr_rate, axis=1)
    return within(gyr, params.gyr_dev) & within(acc, params.acc_dev) & slow


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) of every run of True in a [T] bool mask."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


def free_fall_windows(acc: np.ndarray, rate_hz: float, params: SegmentationParams) -> list[tuple[int, int]]:
    """Trimmed free-fall windows [start, stop) of a board: acc [T, S, 3] raw m/s²."""
    falling = np.median(np.linalg.norm(acc, axis=-1), axis=1) < params.fall_acc
    trim = int(round(params.fall_trim_s * rate_hz))
    return [
        (a + trim, b - trim) for a, b in runs(falling) if b - a >= params.min_fall_s * rate_hz and b - a > 2 * trim + 1
    ]


def full_turn_ends(
    mag: np.ndarray,
    m0: np.ndarray,
    turned: np.ndarray,
    start: int,
    params: SegmentationParams,
    rate_dt: np.ndarray | None = None,
) -> tuple[float, ...]:
    """Fractional sample indices (absolute) where the board completes a full turn (eq. 3.4, Fig. 3.9).

    mag: [L, S, 3] raw µT of a dynamic segment that starts at sample ``start``; m0: [S, 3] the raw field at the
    rest before it; turned: [L] rad, the angle turned at each sample since the segment's start (a raw-gyro
    integral, trapezoid rule): the abscissa of the sub-sample minimum; a
    minimum less than π after the previous end is noise near the same minimum and is dropped. NaN samples
    are skipped.
    """
    diff = mag - m0[None]
    norms = np.linalg.norm(diff, axis=-1)  # [L, S], NaN where a magnetometer has no sample
    d = np.where(np.any(np.isfinite(norms), axis=1), np.nansum(norms, axis=1), np.nan)
    finite = np.isfinite(d)
    if finite.sum() < 3:
        return ()
    d = np.interp(np.arange(d.shape[0]), np.flatnonzero(finite), d[finite])  # across samples without a reading
    if d.shape[0] < 3 or not np.max(d) > 0:
        return ()
    low = d < params.turn_min_depth * np.max(d)
    ends, last = [], 0.0
    for a, b in runs(low):
        if a == 0:
            continue  # the start itself (m = m0 before the board moves)
        i = a + int(np.argmin(d[a:b]))
        if turned[i] - last < np.pi:
            continue
        if i < d.shape[0] - 1:
            ends.append(start + _interpolated_minimum(diff, turned, i, rate_dt))
        elif d[i] < params.turn_stop_depth * np.max(d):
            ends.append(float(start + d.shape[0]))  # stopped on a full turn: it ends in the rest after
        else:
            continue  # stopped short of a full turn
        last = turned[i]
    return tuple(ends)


def _interpolated_minimum(
    diff: np.ndarray, turned: np.ndarray, i: int, rate_dt: np.ndarray | None = None, half: int = 4
) -> float:
    """Fractional sample position where |m − m₀| is least near sample i.

    diff: [L, S, 3] m − m₀ (NaN where absent); turned: [L] rad. Every component of m − m₀ is fitted by a
    cubic in the turned angle over samples i − half … i + half (least squares: the components are smooth
    in the angle, their norm is V-shaped; more samples average the noise; the window widens until it holds 5
    magnetometer readings), |·|² is minimised on a fine grid of angles inside the window, and the angle is
    mapped back to a position with the rate linear between samples (rate_dt [L]: rate × dt per sample, the
    trapezoid that made ``turned``; None: linearly), as :func:`.weak_gyro.interval_integral` integrates.
    """
    n = diff.shape[0]
    while True:
        lo, hi = max(i - half, 0), min(i + half + 1, n)
        ok = np.all(np.isfinite(diff[lo:hi].reshape(hi - lo, -1)), axis=1)
        if ok.sum() >= 5 or (lo == 0 and hi == n) or half > 256:
            break
        half *= 2
    if ok.sum() < 3 or not turned[hi - 1] > turned[lo]:
        return float(i)
    x = turned[lo:hi][ok] - turned[i]
    deg = min(3, int(ok.sum()) - 2)
    coef = np.polynomial.polynomial.polyfit(x, diff[lo:hi][ok].reshape(ok.sum(), -1), deg)  # [deg + 1, 3S]
    phi, width = 0.5 * (x.min() + x.max()), 0.5 * (x.max() - x.min())
    for _ in range(3):  # a grid, then two finer ones around its best point
        grid = np.clip(np.linspace(phi - width, phi + width, 401), x.min(), x.max())
        phi = grid[np.argmin(np.sum(np.polynomial.polynomial.polyval(grid, coef) ** 2, axis=0))]
        width /= 100.0
    phi += turned[i]
    j = int(np.clip(np.searchsorted(turned, phi, side="right") - 1, 0, n - 2))
    return j + _fraction(phi - turned[j], turned[j + 1] - turned[j], rate_dt, j)


def _fraction(rise: float, step: float, rate_dt: np.ndarray | None, j: int) -> float:
    """f in [0, 1] where the angle since sample j reaches rise: f r_j + ½ f² (r_j+1 − r_j) = rise (r = rate·dt)."""
    if not step > 0:
        return 0.0
    if rate_dt is None:
        return float(np.clip(rise / step, 0.0, 1.0))
    a, b = 0.5 * (rate_dt[j + 1] - rate_dt[j]), rate_dt[j]
    if abs(a) < 1e-12 * max(abs(b), 1e-300):
        return float(np.clip(rise / b, 0.0, 1.0)) if b > 0 else 0.0
    disc = max(b * b + 4 * a * rise, 0.0)
    return float(np.clip((-b + np.sqrt(disc)) / (2 * a), 0.0, 1.0))


def segment(
    acc: np.ndarray, gyr: np.ndarray, mag: np.ndarray, rate_hz: float, params: SegmentationParams | None = None
) -> Segmentation:
    """Segment a board recording (raw acc m/s², gyr rad/s, mag µT, each [T, S, 3]) into rests and dynamic parts."""
    params = params or SegmentationParams()
    static = static_mask(acc, gyr, rate_hz, params)
    margin = int(round(params.margin_s * rate_hz))
    rests = [(a, b) for a, b in runs(static) if b - a >= params.min_rest_s * rate_hz]
    falls = free_fall_windows(acc, rate_hz, params)
    out = Segmentation(static=static)
    for k, (a, b) in enumerate(rests):
        if k > 0:
            out.segments.append(_dynamic(rests[k - 1], (a, b), acc, gyr, mag, rate_hz, falls, margin, params))
        out.segments.append(Segment("rest", a, b, (a + margin, b - margin)))
    return out


def _dynamic(before, after, acc, gyr, mag, rate_hz, falls, margin, params) -> Segment:
    start, stop = before[1], after[0]
    fall = [(a, b) for a, b in falls if start <= a and b <= stop]
    if fall:
        return Segment("fall", start, stop, fall[0])
    dt = 1.0 / rate_hz
    rest_gyr = np.nanmean(gyr[before[0] + margin : before[1] - margin], axis=0)
    rate = np.median(np.linalg.norm(gyr[start:stop] - rest_gyr, axis=-1), axis=1)
    turned = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]))]) * dt  # trapezoid, at each sample
    if turned[-1] > params.min_turn_fraction * 2 * np.pi:
        m0 = np.nanmean(mag[before[0] + margin : before[1] - margin], axis=0)
        ends = full_turn_ends(mag[start:stop], m0, turned, start, params, rate * dt)
        if ends:
            return Segment("turns", start, stop, (start, stop), ends)
    return Segment("transition", start, stop, (start, stop))
