"""Segment orientations on a common 60-Hz timeline of hub time, streaming and batch (thesis eq. 7.2a–b).

:class:`SegmentTracker` takes each sensor's fusion output as it arrives (any rate, any batching),
resamples it onto a grid of hub time — multiples of ``step_ns = round(1e9 / rate_hz)`` — applies the
calibration and the drift correction (:mod:`.drift`), and hands out :class:`SegmentBlock` frames.

* A grid time g is *ready* when every calibrated sensor has a sample at or after g, or when g is more
  than ``stale_after_s`` behind the newest sample of any sensor; sensors without data around g are then
  **stale**.
* Orientation at g: slerp between the two samples that bracket g (exact for a constant-rate rotation).
* σ (rad): per sample ``sqrt(λ_max(cov))``, the 1-σ angle about the worst axis of the fusion's
  world-frame orientation covariance (conservative: the largest per-axis standard deviation), linearly
  interpolated between the bracketing samples. The calibration's rotations are exact, so σ passes to
  the segment unchanged. No covariance (None): σ = NaN.
* Stale (no sample after g, or the bracketing samples more than ``stale_after_s`` apart): the
  orientation is held from the nearest earlier sample (NaN when there is none), the stale flag is
  set, and σ grows with the age a of the held sample: ``σ = sqrt(σ₀² + (STALE_SIGMA_RATE · a)²)``,
  ``STALE_SIGMA_RATE`` = 1 rad/s (a typical limb speed: the held value may be that far off), capped
  at π. A held value is never passed off as fresh.
* Bad input never crashes the tracker: samples of a sensor not in the calibration are ignored and
  counted (:attr:`SegmentTracker.ignored`), samples at or before the sensor's newest one (a time jump
  backwards, a repeated batch) are dropped and counted (:attr:`SegmentTracker.dropped`), NaN
  orientations are dropped and counted, and a gap in all sensors' data of more than ``max_skip_s`` restarts the
  grid just before the new data (an event ``time_jump`` with the skipped frame count) rather than
  emitting hours of stale frames. Wrong array shapes raise ValueError (a programming error, not data).

:func:`segments_from_orientations` is the batch form for files; it runs the same tracker.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

from imocap.core import rotations as rot
from imocap.core.anatomy.calibration import AnatomyCalibration
from imocap.core.anatomy.drift import DriftParams, DriftState, drift_update

#: rad/s, growth of a stale sensor's σ with the age of its held sample.
STALE_SIGMA_RATE = 1.0


@dataclass
class SegmentBlock:
    """T frames of K segments on the grid.

    t_ns: [T] int64 hub time; segments: [K] SMPL joint names; sensors: [K] the sensor on each;
    q_world_from_segment: [T, K, 4] ENU; sigma: [T, K] rad (1-σ, see module docstring; NaN unknown);
    stale: [T, K] bool; events: dicts (drift corrections: kind, sensor, segment, angle_rad, t_ns; time
    jumps: kind, skipped_frames, t_ns); acc: [T, K, 3] m/s² resampled accelerometer (NaN where none).
    """

    t_ns: np.ndarray
    segments: tuple[str, ...]
    sensors: tuple[str, ...]
    q_world_from_segment: np.ndarray
    sigma: np.ndarray
    stale: np.ndarray
    events: list = field(default_factory=list)
    acc: np.ndarray | None = None

    @property
    def n_frames(self) -> int:
        return int(self.t_ns.shape[0])

    @staticmethod
    def concatenate(blocks: list[SegmentBlock]) -> SegmentBlock:
        """One block of several consecutive ones (at least one)."""
        b0 = blocks[0]
        return SegmentBlock(
            t_ns=np.concatenate([b.t_ns for b in blocks]),
            segments=b0.segments,
            sensors=b0.sensors,
            q_world_from_segment=np.concatenate([b.q_world_from_segment for b in blocks]),
            sigma=np.concatenate([b.sigma for b in blocks]),
            stale=np.concatenate([b.stale for b in blocks]),
            events=[e for b in blocks for e in b.events],
            acc=None if b0.acc is None else np.concatenate([b.acc for b in blocks]),
        )


def sigma_from_cov(cov: np.ndarray) -> np.ndarray:
    """1-σ angle (rad) about the worst axis: sqrt(largest eigenvalue) of cov [..., 3, 3] rad² → [...]."""
    cov = np.asarray(cov, dtype=float)
    ok = np.all(np.isfinite(cov), axis=(-1, -2))
    ev = np.linalg.eigvalsh(np.where(ok[..., None, None], cov, 0.0))[..., -1]
    return np.where(ok, np.sqrt(np.maximum(ev, 0.0)), np.nan)


class _Buffer:
    """One sensor's samples not yet behind the grid: t [n] int64, q [n, 4], sigma [n], acc [n, 3]."""

    def __init__(self) -> None:
        self.t = np.zeros(0, dtype=np.int64)
        self.q = np.zeros((0, 4))
        self.sigma = np.zeros(0)
        self.acc = np.zeros((0, 3))
        self.newest: int | None = None  # newest time ever accepted

    def add(self, t, q, sigma, acc) -> None:
        self.t = np.concatenate([self.t, t])
        self.q = np.concatenate([self.q, q])
        self.sigma = np.concatenate([self.sigma, sigma])
        self.acc = np.concatenate([self.acc, acc])
        self.newest = int(self.t[-1])

    def drop_before(self, g: int) -> None:
        """Keep the last sample at or before g and everything after it."""
        k = int(np.searchsorted(self.t, g, side="right")) - 1
        if k > 0:
            self.t, self.q, self.sigma, self.acc = self.t[k:], self.q[k:], self.sigma[k:], self.acc[k:]

    def sample(self, g: np.ndarray, stale_ns: int):
        """(q [G, 4], sigma [G], acc [G, 3], stale [G]) at grid times g [G] (see :func:`_sample_many`)."""
        q, sig, acc, stale = _sample_many([self], g, stale_ns)
        return q[:, 0], sig[:, 0], acc[:, 0], stale[:, 0]


def _sample_many(bufs: list[_Buffer], g: np.ndarray, stale_ns: int):
    """Every buffer at grid times g [G]: (q [G, S, 4], sigma [G, S], acc [G, S, 3], stale [G, S]).

    Bracketing samples are gathered per sensor, then slerp, interpolation and the stale rules run once
    on the whole [G, S] block.
    """
    G, S = g.shape[0], len(bufs)
    J = np.zeros((G, S), dtype=np.int64)
    N = np.ones(S, dtype=np.int64)
    T_lo = np.broadcast_to(g[:, None], (G, S)).copy()
    T_hi = T_lo.copy()
    Q_lo = np.tile(rot.IDENTITY, (G, S, 1))
    Q_hi = Q_lo.copy()
    SIG_lo = np.zeros((G, S))
    SIG_hi = np.zeros((G, S))
    ACC_lo = np.zeros((G, S, 3))
    ACC_hi = np.zeros((G, S, 3))
    empty = np.zeros(S, dtype=bool)
    for s, b in enumerate(bufs):
        n = b.t.shape[0]
        if n == 0:
            empty[s] = True
            continue
        j = np.searchsorted(b.t, g, side="right")  # first sample after g
        lo = np.clip(j - 1, 0, n - 1)
        hi = np.clip(j, 0, n - 1)
        J[:, s], N[s] = j, n
        T_lo[:, s], T_hi[:, s] = b.t[lo], b.t[hi]
        Q_lo[:, s], Q_hi[:, s] = b.q[lo], b.q[hi]
        SIG_lo[:, s], SIG_hi[:, s] = b.sigma[lo], b.sigma[hi]
        ACC_lo[:, s], ACC_hi[:, s] = b.acc[lo], b.acc[hi]
    return interpolate(g[:, None], J, N[None], T_lo, T_hi, Q_lo, Q_hi, SIG_lo, SIG_hi, ACC_lo, ACC_hi, empty, stale_ns)


def interpolate(gg, J, N, T_lo, T_hi, Q_lo, Q_hi, SIG_lo, SIG_hi, ACC_lo, ACC_hi, empty, stale_ns: int):
    """The resampling rules of the module docstring on gathered bracketing samples, for any batch [..., S].

    gg: grid times [..., 1] int64 (broadcast over sensors); J: [..., S] index of the first sample after
    g; N: sample counts (broadcast to [..., S]); T_lo/T_hi [..., S] int64, Q_lo/Q_hi [..., S, 4],
    SIG_lo/SIG_hi [..., S] rad, ACC_lo/ACC_hi [..., S, 3] m/s²: the samples at lo = clip(J − 1) and
    hi = clip(J); empty: bool (broadcast to [..., S]), sensors without any sample.
    Returns (q [..., S, 4], sigma [..., S], acc [..., S, 3], stale [..., S]).
    """
    exact = T_lo == gg
    inside = (J > 0) & (J < N)
    span = np.where(inside, T_hi - T_lo, 1).astype(float)
    f = np.where(inside & ~exact, (gg - T_lo) / np.maximum(span, 1.0), 0.0)
    q = rot.slerp(Q_lo, Q_hi, f)
    sig = (1 - f) * SIG_lo + f * SIG_hi
    acc = (1 - f)[..., None] * ACC_lo + f[..., None] * ACC_hi
    before_first = J == 0
    stale = ~(exact | inside) | (inside & ~exact & (T_hi - T_lo > stale_ns))
    # held values: after the last sample (age g - t_last), or before the first sample (no data yet)
    held = stale & ~inside
    q = np.where(held[..., None], np.where(before_first[..., None], np.nan, Q_lo), q)
    acc = np.where(held[..., None], np.nan, acc)
    sig = np.where(held, np.where(before_first, np.pi, SIG_lo), sig)
    age = np.where(inside, np.minimum(gg - T_lo, T_hi - gg), np.where(before_first, 0, gg - T_lo)) * 1e-9
    grown = np.minimum(np.sqrt(np.nan_to_num(sig, nan=0.0) ** 2 + (STALE_SIGMA_RATE * age) ** 2), np.pi)
    sig = np.where(stale, grown, sig)
    if np.any(empty):  # never had a sample
        empty = np.broadcast_to(empty, stale.shape)
        q = np.where(empty[..., None], np.nan, q)
        sig = np.where(empty, np.pi, sig)
        acc = np.where(empty[..., None], np.nan, acc)
        stale = stale | empty
    return q, sig, acc, stale


def checked_samples(sensor: str, t_ns, q_world_from_sensor, cov, acc) -> tuple[np.ndarray, np.ndarray] | None:
    """(t_ns [N] int64, q [N, 4]) of one sensor's pushed samples, None for an empty push; ValueError naming the
    array when a shape is wrong (a programming error, not data): q [N, 4], cov [N, 3, 3] or None, acc [N, 3] or None."""
    t = np.atleast_1d(np.asarray(t_ns, dtype=np.int64))
    q = np.asarray(q_world_from_sensor, dtype=float)
    N = t.shape[0]
    if N == 0 and q.size == 0:
        return None
    if q.shape != (N, 4):
        raise ValueError(f"anatomy: {sensor}: q has shape {np.shape(q_world_from_sensor)}, expected ({N}, 4)")
    if cov is not None and np.shape(cov) != (N, 3, 3):
        raise ValueError(f"anatomy: {sensor}: cov has shape {np.shape(cov)}, expected ({N}, 3, 3)")
    if acc is not None and np.shape(acc) != (N, 3):
        raise ValueError(f"anatomy: {sensor}: acc has shape {np.shape(acc)}, expected ({N}, 3)")
    return t, q


class SegmentTracker:
    """Streaming resampler + calibration + drift correction for one subject (see module docstring).

    calibration: the subject's :class:`AnatomyCalibration`; rate_hz: output grid rate (Hz, 30–120);
    stale_after_s: s a frame may wait for a late sensor before it goes out with that sensor stale;
    drift_params: :class:`DriftParams` (None: the defaults, drift correction on; ``enabled=False``
    turns it off); max_skip_s: a forward jump of the newest sample beyond this restarts the grid.
    """

    def __init__(
        self,
        calibration: AnatomyCalibration,
        rate_hz: float = 60.0,
        stale_after_s: float = 0.1,
        drift_params: DriftParams | None = None,
        max_skip_s: float = 2.0,
    ) -> None:
        if not 1.0 <= rate_hz <= 1000.0:
            raise ValueError(f"anatomy: output rate {rate_hz} Hz is outside 1–1000 Hz (30–120 is usual)")
        if stale_after_s <= 0:
            raise ValueError(f"anatomy: stale_after_s must be positive, got {stale_after_s}")
        self.calibration = calibration
        self.rate_hz = float(rate_hz)
        self.step_ns = int(round(1e9 / rate_hz))
        self.stale_ns = int(round(stale_after_s * 1e9))
        self.max_skip_ns = int(round(max_skip_s * 1e9))
        self.drift_params = DriftParams() if drift_params is None else drift_params
        self.drift_state = DriftState.initial(calibration)
        self._buf = {s: _Buffer() for s in calibration.sensors}
        self._next: int | None = None  # next grid time to emit
        #: samples ignored because the sensor is not in the calibration, by sensor name
        self.ignored: dict[str, int] = defaultdict(int)
        #: samples dropped per sensor: at or before its newest sample (time going backwards) or NaN
        self.dropped: dict[str, int] = defaultdict(int)
        self._pending_events: list = []

    @property
    def next_t_ns(self) -> int | None:
        """Hub time of the next frame :meth:`pull` will emit (None before any sample)."""
        return self._next

    def push(
        self,
        sensor: str,
        t_ns: np.ndarray,
        q_world_from_sensor: np.ndarray,
        cov: np.ndarray | None = None,
        acc: np.ndarray | None = None,
    ) -> int:
        """Add N samples of one sensor: t_ns [N] int64 hub time, q_world_from_sensor [N, 4] (its earth
        frame), cov [N, 3, 3] rad² or None, acc [N, 3] m/s² or None. Returns how many were kept."""
        checked = checked_samples(sensor, t_ns, q_world_from_sensor, cov, acc)
        if checked is None:
            return 0
        t, q = checked
        N = t.shape[0]
        if sensor not in self._buf:
            self.ignored[sensor] += N
            return 0
        if N == 0:
            return 0
        buf = self._buf[sensor]
        last = buf.newest if buf.newest is not None else np.iinfo(np.int64).min
        prev_max = np.maximum.accumulate(np.concatenate([[last], t[:-1]]))
        keep = (t > prev_max) & np.all(np.isfinite(q), axis=-1)
        self.dropped[sensor] += int(N - keep.sum())
        if not keep.any():
            return 0
        sig = sigma_from_cov(cov[keep]) if cov is not None else np.full(int(keep.sum()), np.nan)
        a = np.asarray(acc, dtype=float)[keep] if acc is not None else np.full((int(keep.sum()), 3), np.nan)
        buf.add(t[keep], rot.normalize(q[keep]), sig, a)
        return int(keep.sum())

    def _ceil_grid(self, t: int) -> int:
        return -((-int(t)) // self.step_ns) * self.step_ns

    def pull(self, flush: bool = False) -> SegmentBlock | None:
        """Every ready frame (module docstring) not yet emitted, or None. flush: also emit the frames up
        to the newest sample now (end of a stream), with late sensors stale."""
        newest = [b.newest for b in self._buf.values() if b.newest is not None]
        if not newest:
            return None
        newest_t = max(newest)
        if self._next is None:
            self._next = self._ceil_grid(min(int(b.t[0]) for b in self._buf.values() if b.t.size))
        # a gap in every sensor's data longer than max_skip_s: restart the grid after it
        ahead = [
            int(b.t[np.searchsorted(b.t, self._next)]) for b in self._buf.values() if b.t.size and b.t[-1] >= self._next
        ]
        if ahead and min(ahead) - self._next > self.max_skip_ns:
            restart = self._ceil_grid(min(ahead)) - self.step_ns
            skipped = (restart - self._next) // self.step_ns
            self._pending_events.append({"kind": "time_jump", "skipped_frames": int(skipped), "t_ns": int(restart)})
            self._next = restart
        all_passed = min(b.newest if b.newest is not None else np.iinfo(np.int64).min for b in self._buf.values())
        last_ready = max(all_passed, newest_t - self.stale_ns - 1)
        if flush:
            last_ready = newest_t
        if last_ready < self._next:
            return None
        g = np.arange(self._next, last_ready + 1, self.step_ns, dtype=np.int64)
        self._next = int(g[-1]) + self.step_ns
        return self._frames(g)

    def _frames(self, g: np.ndarray) -> SegmentBlock:
        cal = self.calibration
        bufs = [self._buf[name] for name in cal.sensors]
        q, sig, acc, stale = _sample_many(bufs, g, self.stale_ns)
        for buf in bufs:
            buf.drop_before(int(g[-1]))
        have_acc = np.any(np.isfinite(acc))
        self.drift_state, offsets, _, events = drift_update(
            self.drift_state, self.drift_params, cal, g, q, acc if have_acc else None, fresh=~stale
        )
        seg = cal.apply(q, offsets)
        ev = self._pending_events + [e.to_dict() for e in events]
        self._pending_events = []
        return SegmentBlock(g, cal.segments, cal.sensors, seg, sig, stale, ev, acc)


def segments_from_orientations(
    calibration: AnatomyCalibration,
    t_ns: np.ndarray,
    q_world_from_sensor: np.ndarray,
    cov: np.ndarray | None = None,
    rate_hz: float = 60.0,
    *,
    acc: np.ndarray | None = None,
    sensors: tuple[str, ...] | list[str] | None = None,
    drift_params: DriftParams | None = None,
    stale_after_s: float = 0.1,
) -> SegmentBlock:
    """Batch form of :class:`SegmentTracker` for a whole recording.

    t_ns: [T] int64 hub time; q_world_from_sensor: [T, S, 4]; cov: [T, S, 3, 3] rad² or None;
    rate_hz: output grid (Hz); acc: [T, S, 3] m/s² or None (drift detection); sensors: [S] names of
    the columns (default: the calibration's order). Returns every grid frame from the first sample to
    the last (NaN rows of q count as missing samples).
    """
    names = tuple(calibration.sensors if sensors is None else sensors)
    q = np.asarray(q_world_from_sensor, dtype=float)
    if q.ndim != 3 or q.shape[1:] != (len(names), 4):
        raise ValueError(f"anatomy: orientations have shape {q.shape}, expected [T, {len(names)}, 4]")
    tr = SegmentTracker(calibration, rate_hz, stale_after_s, drift_params)
    for s, name in enumerate(names):
        tr.push(name, t_ns, q[:, s], None if cov is None else cov[:, s], None if acc is None else acc[:, s])
    block = tr.pull(flush=True)
    if block is None:
        S = len(calibration.sensors)
        e = np.zeros((0, S))
        return SegmentBlock(
            np.zeros(0, np.int64), calibration.segments, calibration.sensors, np.zeros((0, S, 4)), e, e.astype(bool)
        )
    return block


def resample(t_ns: np.ndarray, q: np.ndarray, grid_ns: np.ndarray, stale_after_s: float = 1.0) -> np.ndarray:
    """Slerp orientations q [T, S, 4] at t_ns [T] to grid_ns [G] → [G, S, 4] (NaN outside the samples)."""
    q = np.asarray(q, dtype=float)
    out = np.empty((len(grid_ns), q.shape[1], 4))
    g = np.asarray(grid_ns, dtype=np.int64)
    for s in range(q.shape[1]):
        b = _Buffer()
        b.add(np.asarray(t_ns, dtype=np.int64), rot.normalize(q[:, s]), np.zeros(len(t_ns)), np.zeros((len(t_ns), 3)))
        qs, _, _, stale = b.sample(g, int(stale_after_s * 1e9))
        out[:, s] = np.where((stale & ((g < b.t[0]) | (g > b.t[-1])))[:, None], np.nan, qs)
    return out
