"""Repetitions of an exercise and the range of motion of each, from one joint angle over time.

Peak detection (scipy.signal.find_peaks) on the angle in degrees, lightly smoothed (a centred moving average
of ``smooth_s``): a repetition is one excursion from a valley up to a peak and back down to the next valley.

- Peaks are maxima whose *prominence* (height above the higher of the two valleys that bound them) is at least
  ``min_excursion_deg``, at least ``min_period_s`` apart: small wobbles and noise are not repetitions.
- Each peak's repetition runs from the lowest point between the previous peak (or the start) and it, to the lowest
  point between it and the next peak (or the end).
- Its range of motion is ``max − min`` of the (smoothed) angle inside it, in degrees.
- ``invert=True`` counts valleys instead (an exercise whose working direction makes the angle smaller, e.g.
  a joint whose flexion is negative in its sequence).

Against a target range ``[target_min_deg, target_max_deg]`` that the therapist sets, a repetition *reaches the
target* when its maximum is at least ``target_max_deg`` and its minimum at most ``target_min_deg`` (each within
``tolerance_deg``); ``coverage`` is the fraction of the target range the repetition swept (0–1).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.signal import find_peaks


@dataclass(frozen=True)
class RepetitionParams:
    """min_excursion_deg: least prominence of a repetition's peak; min_period_s: least time between two peaks;
    smooth_s: moving-average window before detection (0 = none); invert: count valleys instead of peaks."""

    min_excursion_deg: float = 15.0
    min_period_s: float = 0.8
    smooth_s: float = 0.15
    invert: bool = False


@dataclass(frozen=True)
class Target:
    """The therapist's target range (deg) and how close counts as reached (deg)."""

    min_deg: float
    max_deg: float
    tolerance_deg: float = 2.0

    def __post_init__(self) -> None:
        if not self.max_deg > self.min_deg:
            raise ValueError(f"exercise: target range {self.min_deg:g}–{self.max_deg:g}° must have max > min")


@dataclass(frozen=True)
class Repetition:
    """One repetition: start/peak/end times (s, same clock as the input), min/max/ROM of the angle (deg), and
    against a target: reached and coverage (None without a target)."""

    start_s: float
    peak_s: float
    end_s: float
    min_deg: float
    max_deg: float
    rom_deg: float
    reached: bool | None = None
    coverage: float | None = None

    def as_dict(self) -> dict:
        return {k: (round(v, 3) if isinstance(v, float) else v) for k, v in asdict(self).items()}


def _smooth(x: np.ndarray, n: int) -> np.ndarray:
    if n <= 1:
        return x
    pad = np.pad(x, (n // 2, n - 1 - n // 2), mode="edge")
    return np.convolve(pad, np.ones(n) / n, mode="valid")


def _judge(lo: float, hi: float, target: Target | None) -> tuple[bool | None, float | None]:
    if target is None:
        return None, None
    reached = hi >= target.max_deg - target.tolerance_deg and lo <= target.min_deg + target.tolerance_deg
    swept = max(0.0, min(hi, target.max_deg) - max(lo, target.min_deg))
    return bool(reached), swept / (target.max_deg - target.min_deg)


def repetitions(
    t_s: np.ndarray, angle_deg: np.ndarray, params: RepetitionParams = RepetitionParams(), target: Target | None = None
) -> list[Repetition]:
    """Repetitions in one angle signal. t_s: [T] s increasing; angle_deg: [T] deg (NaN samples are held).
    Returns them in time order (empty for fewer than 3 samples)."""
    t = np.asarray(t_s, dtype=float)
    a = np.asarray(angle_deg, dtype=float)
    if t.shape != a.shape or t.ndim != 1:
        raise ValueError(f"exercise: t_s {t.shape} and angle_deg {a.shape} must be two [T] arrays")
    finite = np.isfinite(a)
    if len(a) < 3 or not finite.any():
        return []
    a = np.interp(t, t[finite], a[finite])  # hold over gaps
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    s = _smooth(a, int(round(params.smooth_s / dt)) if dt > 0 else 1)
    work = -s if params.invert else s
    peaks, _ = find_peaks(work, prominence=params.min_excursion_deg, distance=max(1, int(params.min_period_s / dt)))
    out = []
    for k, p in enumerate(peaks):
        left = peaks[k - 1] if k > 0 else 0
        right = peaks[k + 1] if k + 1 < len(peaks) else len(s) - 1
        i0 = left + int(np.argmin(work[left : p + 1]))
        i1 = p + int(np.argmin(work[p : right + 1]))
        seg = s[i0 : i1 + 1]
        lo, hi = float(seg.min()), float(seg.max())
        reached, coverage = _judge(lo, hi, target)
        out.append(Repetition(float(t[i0]), float(t[p]), float(t[i1]), lo, hi, hi - lo, reached, coverage))
    return out


def summary(reps: list[Repetition]) -> dict:
    """count, reached (how many reached the target, None without one), mean and min ROM (deg)."""
    roms = [r.rom_deg for r in reps]
    judged = [r.reached for r in reps if r.reached is not None]
    return {
        "count": len(reps),
        "reached": sum(judged) if judged else None,
        "rom_mean_deg": round(float(np.mean(roms)), 2) if roms else None,
        "rom_min_deg": round(float(np.min(roms)), 2) if roms else None,
    }
