"""Smooth time profiles for procedural motion: minimum-jerk moves, keyframe tracks, periodic curves, smooth noise.

Everything here is a pure function of time (s) or phase (cycles), so a motion can be evaluated at any
frame rate. Keyframe tracks move between keys along minimum-jerk (quintic) curves: zero velocity and
acceleration at every key, the velocity profile human point-to-point movements follow (Flash & Hogan
1985), so a hold–move–hold exercise repetition is C² everywhere.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.interpolate import CubicSpline


def min_jerk(x: np.ndarray) -> np.ndarray:
    """Minimum-jerk blend s(x) = 10x³ − 15x⁴ + 6x⁵ for x clipped to [0, 1]; s(0)=0, s(1)=1, s', s'' = 0 at both ends."""
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    return x**3 * (10.0 + x * (-15.0 + 6.0 * x))


#: Peak velocity of min_jerk over a unit move (at x = ½): 15/8.
MIN_JERK_PEAK_VELOCITY = 15.0 / 8.0
#: Peak |acceleration| of min_jerk over a unit move: 10/√3.
MIN_JERK_PEAK_ACCELERATION = 10.0 / np.sqrt(3.0)


def keyframes(t: np.ndarray, times: Sequence[float], values: Sequence[float] | np.ndarray) -> np.ndarray:
    """Hold–move–hold track through keys: value(t) [T] (or [T, D] for values [K, D]).

    times: [K] s, strictly increasing; values: [K] or [K, D]. Between consecutive keys the value moves
    along a minimum-jerk curve; before the first key and after the last it holds.
    """
    t = np.asarray(t, dtype=float)
    times = np.asarray(times, dtype=float)
    values = np.asarray(values, dtype=float)
    if times.ndim != 1 or len(times) < 1 or values.shape[0] != len(times):
        raise ValueError(f"keyframes: need K times and K values, got {times.shape} and {values.shape}")
    if np.any(np.diff(times) <= 0):
        raise ValueError("keyframes: key times must be strictly increasing")
    if len(times) == 1:
        return np.broadcast_to(values[0], (*t.shape, *values.shape[1:])).copy()
    k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    x = (t - times[k]) / (times[k + 1] - times[k])
    s = min_jerk(x)
    if values.ndim > 1:
        s = s[..., None]
    return values[k] + s * (values[k + 1] - values[k])


def periodic_curve(points: Sequence[tuple[float, float]]) -> CubicSpline:
    """Periodic C² cubic spline through (phase, value) points, phase in [0, 1); evaluate at any phase (mod 1).

    The curve closes on itself: the value at phase 1 equals the value at phase 0 (the first point).
    """
    ph = np.array([p for p, _ in points], dtype=float)
    val = np.array([v for _, v in points], dtype=float)
    if ph[0] != 0.0 or np.any(np.diff(ph) <= 0) or ph[-1] >= 1.0:
        raise ValueError("periodic_curve: phases must start at 0, increase, and stay below 1")
    spline = CubicSpline(np.append(ph, 1.0), np.append(val, val[0]), bc_type="periodic")
    return spline


def eval_periodic(spline: CubicSpline, phase: np.ndarray) -> np.ndarray:
    """Value of a :func:`periodic_curve` at phases [...] (cycles; any real number, taken mod 1)."""
    return spline(np.mod(phase, 1.0))


def smooth_noise(
    n: int, rate_hz: float, cutoff_hz: float, rng: np.random.Generator, dims: int = 1, low_fraction: float = 0.05
) -> np.ndarray:
    """Band-limited Gaussian noise [n, dims] with unit standard deviation, energy in [low_fraction, 1]·``cutoff_hz``.

    Built from random-phase sinusoids below the cutoff (a few dozen), so it is smooth at any rate and
    deterministic for a given generator state.
    """
    t = np.arange(n) / rate_hz
    n_comp = 24
    freqs = rng.uniform(low_fraction * cutoff_hz, cutoff_hz, size=(n_comp, dims))
    phases = rng.uniform(0.0, 2 * np.pi, size=(n_comp, dims))
    amps = rng.normal(size=(n_comp, dims))
    out = np.einsum("cd,tcd->td", amps, np.sin(2 * np.pi * freqs[None] * t[:, None, None] + phases[None]))
    std = np.sqrt(0.5 * np.sum(amps**2, axis=0))
    return out / np.maximum(std, 1e-12)


def ramp(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """Minimum-jerk ramp from 0 (t ≤ t0) to 1 (t ≥ t1); t [...] s."""
    if t1 <= t0:
        return (np.asarray(t) >= t0).astype(float)
    return min_jerk((np.asarray(t, dtype=float) - t0) / (t1 - t0))


def envelope(t: np.ndarray, duration: float, rise: float) -> np.ndarray:
    """0 → 1 → 0 envelope over [0, duration] with minimum-jerk rise and fall of ``rise`` s each."""
    rise = min(rise, 0.5 * duration)
    return ramp(t, 0.0, rise) * (1.0 - ramp(t, duration - rise, duration))


def repetition_profile(
    t: np.ndarray,
    seconds: float,
    period_s: float,
    rng: np.random.Generator,
    amplitude_jitter: float = 0.1,
    hold_top: float = 0.15,
    hold_bottom: float = 0.15,
    lead_s: float = 0.5,
    return_index: bool = False,
):
    """Hold–move–hold repetitions [T] in [0, 1]: 0 is the start posture, 1 (± jitter) the full excursion.

    t: [T] s; the repetitions fill ``seconds`` after ``lead_s`` of stillness at both ends, each about
    ``period_s`` long (an integer number, each period jittered ±10%): rise, hold_top (fraction of the
    period), return, hold_bottom. Per-repetition amplitude is 1 − |N(0, amplitude_jitter)|, so it never
    exceeds 1 (generators can then scale to their range limit safely). With ``return_index`` also
    returns the repetition index [T] (int, 0-based; it changes only where the profile is 0, so a
    generator can alternate sides or directions per repetition without jumps).
    """
    active = max(seconds - 2 * lead_s, 1e-3)
    n = max(1, int(round(active / period_s)))
    periods = rng.uniform(0.9, 1.1, size=n)
    periods *= active / periods.sum()
    move = 0.5 * (1.0 - hold_top - hold_bottom)
    times, values = [0.0, lead_s], [0.0, 0.0]
    starts = []
    start = lead_s
    for p in periods:
        a = 1.0 - min(abs(rng.normal(0.0, amplitude_jitter)), 0.5)
        starts.append(start)
        times += [start, start + move * p, start + (move + hold_top) * p, start + (2 * move + hold_top) * p]
        values += [0.0, a, a, 0.0]
        start += p
    times.append(max(seconds, start + 1e-3))
    values.append(0.0)
    times_a = np.array(times)
    keep = np.concatenate([[True], np.diff(times_a) > 1e-9])
    prof = keyframes(t, times_a[keep], np.array(values)[keep])
    if not return_index:
        return prof
    # The index changes in the middle of the rest between repetitions, where the profile is exactly 0.
    ends = np.array([s + (2 * move + hold_top + 0.5 * hold_bottom) * p for s, p in zip(starts, periods, strict=True)])
    index = np.clip(np.searchsorted(ends, np.asarray(t, dtype=float), side="left"), 0, n - 1)
    return prof, index
