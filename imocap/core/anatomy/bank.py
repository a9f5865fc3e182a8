"""Many subjects' segment trackers in one bank, stepped together: the fast form of
:class:`~imocap.core.anatomy.timeline.SegmentTracker`.

A service tracks many subjects, each ~6 sensors sending ~10 samples a message. Per subject the work of
a tick is small (a few frames of six quaternions), so one tracker per subject spends its time in numpy
call overhead. The bank keeps every subject's sample buffers and drift state in arrays — buffers
``t [N, S, L]``, ``q [N, S, L, 4]``, σ, acc, counts ``[N, S]``; drift state ``[N, S, ...]``
(:class:`~imocap.core.anatomy.drift_bank.DriftBankState`) — and each :meth:`SegmentTrackerBank.pull`
runs, for all subjects together:

1. the messages pushed since the last pull: σ from the covariance and normalisation in one call each,
   then copied into the buffers;
2. per subject the grid bookkeeping of the tracker (first grid time, time jumps, which frames are
   ready) on ``[N]`` arrays;
3. the due subjects' ready frames, padded to the longest ``[M, G]``: bracketing samples by counting,
   slerp, σ and the stale rules (:func:`~imocap.core.anatomy.timeline.interpolate`, the tracker's
   code); buffers trimmed;
4. drift correction (:func:`~imocap.core.anatomy.drift_bank.drift_update_bank`) and the calibration
   (eq. 7.2a–b) on the whole block.

Every rule is the tracker's (module docstring of :mod:`.timeline`): frames come out once each and in
order per subject, whenever each subject's sensors make them ready; stale per subject and sensor;
bad input dropped and counted. tests/core/anatomy/test_anatomy_bank.py holds the bank equal to N
trackers frame for frame. All subjects of a bank have the same sensors (the calibration's order).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Hashable

import numpy as np

from imocap.core import rotations as rot
from imocap.core.anatomy.calibration import AnatomyCalibration
from imocap.core.anatomy.drift import DriftParams, DriftState
from imocap.core.anatomy.drift_bank import DriftBankState, drift_update_bank
from imocap.core.anatomy.timeline import SegmentBlock, checked_samples, interpolate, sigma_from_cov

_MIN = np.iinfo(np.int64).min
_MAX = np.iinfo(np.int64).max


class SegmentTrackerBank:
    """Streaming resampler + calibration + drift correction for many subjects (see module docstring).

    sensors: [S] the sensor names every subject's calibration has, in its order; rate_hz,
    stale_after_s, drift_params, max_skip_s: as :class:`~imocap.core.anatomy.timeline.SegmentTracker`
    (one setting for the bank). Subjects are any hashable keys (the service uses the subject name).
    """

    def __init__(
        self,
        sensors: tuple[str, ...] | list[str],
        rate_hz: float = 60.0,
        stale_after_s: float = 0.1,
        drift_params: DriftParams | None = None,
        max_skip_s: float = 2.0,
        capacity: int = 8,
    ) -> None:
        if not 1.0 <= rate_hz <= 1000.0:
            raise ValueError(f"anatomy: output rate {rate_hz} Hz is outside 1–1000 Hz (30–120 is usual)")
        if stale_after_s <= 0:
            raise ValueError(f"anatomy: stale_after_s must be positive, got {stale_after_s}")
        self.sensors = tuple(sensors)
        self._sensor_index = {s: i for i, s in enumerate(self.sensors)}
        self.rate_hz = float(rate_hz)
        self.step_ns = int(round(1e9 / rate_hz))
        self.stale_ns = int(round(stale_after_s * 1e9))
        self.max_skip_ns = int(round(max_skip_s * 1e9))
        self.drift_params = DriftParams() if drift_params is None else drift_params
        S, n, L = len(self.sensors), max(int(capacity), 1), 32
        self._slot: dict[Hashable, int] = {}
        self._keys: list[Hashable | None] = [None] * n
        self._cal: list[AnatomyCalibration | None] = [None] * n
        self._t = np.zeros((n, S, L), np.int64)
        self._q = np.zeros((n, S, L, 4))
        self._sig = np.zeros((n, S, L))
        self._acc = np.zeros((n, S, L, 3))
        self._cnt = np.zeros((n, S), np.int64)
        self._newest = np.full((n, S), _MIN, np.int64)  # newest time ever accepted (_MIN: none)
        self._next = np.zeros(n, np.int64)
        self._has_next = np.zeros(n, bool)
        self._drift = DriftBankState.empty(n, S)
        self._pending: list[tuple] = []  # (slot, sensor index, t, q, cov | None, acc | None), kept samples only
        self._events: dict[int, list] = defaultdict(list)  # time jumps waiting for the next block
        #: samples ignored because the sensor is not in the calibration, by (subject, sensor)
        self.ignored: dict[tuple, int] = defaultdict(int)
        #: samples dropped by (subject, sensor): at or before the sensor's newest sample, or NaN
        self.dropped: dict[tuple, int] = defaultdict(int)

    # --- subjects

    def __contains__(self, key: Hashable) -> bool:
        return key in self._slot

    def __len__(self) -> int:
        return len(self._slot)

    @property
    def subjects(self) -> list[Hashable]:
        return list(self._slot)

    def calibration(self, key: Hashable) -> AnatomyCalibration:
        return self._cal[self._slot_of(key)]

    def add(self, key: Hashable, calibration: AnatomyCalibration, drift_state: DriftState | None = None) -> None:
        """Track ``key`` with ``calibration`` from now on; a subject already here starts afresh (its
        buffered samples are dropped, as a new tracker would). drift_state: where to resume (None: the
        calibration's)."""
        if tuple(calibration.sensors) != self.sensors:
            raise ValueError(
                f"anatomy: the calibration of {key} is for sensors {', '.join(calibration.sensors)}; this bank "
                f"tracks {', '.join(self.sensors)} — calibrate the subject with these sensors"
            )
        if key in self._slot:
            self.remove(key)
        free = [i for i, k in enumerate(self._keys) if k is None]
        if not free:
            self._grow_subjects(2 * len(self._keys))
            free = [i for i, k in enumerate(self._keys) if k is None]
        i = free[0]
        self._slot[key], self._keys[i], self._cal[i] = i, key, calibration
        self._cnt[i] = 0
        self._newest[i] = _MIN
        self._has_next[i] = False
        self._drift.set(i, calibration, drift_state)

    def remove(self, key: Hashable) -> None:
        """Stop tracking ``key`` (its buffered samples and frames not yet pulled are dropped)."""
        i = self._slot.pop(key)
        self._keys[i] = self._cal[i] = None
        self._pending = [p for p in self._pending if p[0] != i]
        self._events.pop(i, None)

    def next_t_ns(self, key: Hashable) -> int | None:
        """Hub time of the next frame :meth:`pull` will emit for ``key`` (None before any sample)."""
        i = self._slot_of(key)
        return int(self._next[i]) if self._has_next[i] else None

    def drift_state(self, key: Hashable) -> DriftState:
        """The drift-correction state of ``key`` (a copy, to save)."""
        return self._drift.get(self._slot_of(key))

    def _slot_of(self, key: Hashable) -> int:
        try:
            return self._slot[key]
        except KeyError:
            raise KeyError(
                f"anatomy: subject {key!r} is not in the bank; add() it with its calibration first"
            ) from None

    def _grow_subjects(self, n: int) -> None:
        old = len(self._keys)
        self._keys += [None] * (n - old)
        self._cal += [None] * (n - old)
        for name in ("_t", "_q", "_sig", "_acc", "_cnt", "_newest", "_next", "_has_next"):
            a = getattr(self, name)
            b = np.full((n, *a.shape[1:]), _MIN if name == "_newest" else 0, a.dtype)
            b[:old] = a
            setattr(self, name, b)
        self._drift.grow(n)

    def _grow_buffers(self, L: int) -> None:
        for name in ("_t", "_q", "_sig", "_acc"):
            a = getattr(self, name)
            b = np.zeros((a.shape[0], a.shape[1], L, *a.shape[3:]), a.dtype)
            b[:, :, : a.shape[2]] = a
            setattr(self, name, b)

    # --- input

    def push(
        self,
        key: Hashable,
        sensor: str,
        t_ns: np.ndarray,
        q_world_from_sensor: np.ndarray,
        cov: np.ndarray | None = None,
        acc: np.ndarray | None = None,
    ) -> int:
        """Add N samples of one sensor of subject ``key``: as
        :meth:`~imocap.core.anatomy.timeline.SegmentTracker.push` (t_ns [N] int64 hub time,
        q_world_from_sensor [N, 4], cov [N, 3, 3] rad² or None, acc [N, 3] m/s² or None). Returns how
        many were kept; they are processed at the next :meth:`pull`."""
        i = self._slot_of(key)
        checked = checked_samples(sensor, t_ns, q_world_from_sensor, cov, acc)
        if checked is None:
            return 0
        t, q = checked
        N = t.shape[0]
        s = self._sensor_index.get(sensor)
        if s is None:
            self.ignored[(key, sensor)] += N
            return 0
        if N == 0:
            return 0
        last = self._newest[i, s]
        if t[0] > last and (N == 1 or (t[1:] > t[:-1]).all()) and np.isfinite(q).all():
            n_keep = N  # the usual message: later than everything before, increasing, finite
        else:
            prev_max = np.maximum.accumulate(np.concatenate([[last], t[:-1]]))
            keep = (t > prev_max) & np.all(np.isfinite(q), axis=-1)
            n_keep = int(keep.sum())
            self.dropped[(key, sensor)] += N - n_keep
            if n_keep == 0:
                return 0
            t, q = t[keep], q[keep]
            cov = None if cov is None else np.asarray(cov)[keep]
            acc = None if acc is None else np.asarray(acc)[keep]
        self._newest[i, s] = t[-1]
        self._pending.append((i, s, t, q, cov, acc))
        return n_keep

    def _ingest(self) -> None:
        """Move the pushed samples into the buffers: normalisation, σ and the copy in one call each."""
        pend, self._pending = self._pending, []
        if not pend:
            return
        ns = np.array([p[2].shape[0] for p in pend])
        rows = np.array([p[0] for p in pend])
        cols = np.array([p[1] for p in pend])
        # where each message starts in its buffer: after the samples there and the earlier messages of the tick
        cnt = self._cnt.tolist()
        starts = []
        for i, s, t, *_ in pend:
            starts.append(cnt[i][s])
            cnt[i][s] += t.shape[0]
        cnt = np.array(cnt, dtype=np.int64)
        if int(cnt.max()) > self._t.shape[2]:
            self._grow_buffers(max(int(cnt.max()), 2 * self._t.shape[2]))
        total = int(ns.sum())
        first = np.cumsum(ns) - ns
        ii = np.repeat(rows, ns)
        ss = np.repeat(cols, ns)
        pos = np.repeat(np.array(starts) - first, ns) + np.arange(total)
        self._t[ii, ss, pos] = np.concatenate([p[2] for p in pend])
        self._q[ii, ss, pos] = rot.normalize(np.concatenate([p[3] for p in pend]))
        sig = np.full(total, np.nan)
        has = np.repeat(np.array([p[4] is not None for p in pend]), ns)
        if has.any():
            sig[has] = sigma_from_cov(np.concatenate([p[4] for p in pend if p[4] is not None]))
        self._sig[ii, ss, pos] = sig
        acc = np.full((total, 3), np.nan)
        has = np.repeat(np.array([p[5] is not None for p in pend]), ns)
        if has.any():
            acc[has] = np.concatenate([p[5] for p in pend if p[5] is not None])
        self._acc[ii, ss, pos] = acc
        self._cnt = cnt

    # --- output

    def _ceil_grid(self, t: np.ndarray) -> np.ndarray:
        return -((-t) // self.step_ns) * self.step_ns

    def pull(self, flush: bool = False) -> dict[Hashable, SegmentBlock]:
        """Every subject's ready frames not yet emitted: {subject: SegmentBlock} for the subjects that
        have any. flush: also emit each subject's frames up to its newest sample (end of a stream)."""
        self._ingest()
        live = np.array([k is not None for k in self._keys]) & np.any(self._cnt > 0, axis=1)
        if not live.any():
            return {}
        cnt, T = self._cnt, self._t
        valid_L = np.arange(T.shape[2])[None, None] < cnt[..., None]  # [N, S, L]
        has = cnt > 0
        start = np.where(has, T[..., 0], _MAX).min(axis=1)
        init = live & ~self._has_next
        self._next = np.where(init, self._ceil_grid(start), self._next)
        self._has_next |= live
        nxt = self._next
        # a gap in every sensor's data longer than max_skip_s: restart the grid after it
        ahead = np.where(valid_L & (T >= nxt[:, None, None]), T, _MAX).min(axis=(1, 2))
        jump = live & (ahead != _MAX) & (ahead - nxt > self.max_skip_ns)
        for i in np.flatnonzero(jump):
            restart = int(self._ceil_grid(ahead[i])) - self.step_ns
            skipped = (restart - int(nxt[i])) // self.step_ns
            self._events[i].append({"kind": "time_jump", "skipped_frames": int(skipped), "t_ns": restart})
            nxt[i] = restart
        newest_t = self._newest.max(axis=1)
        last_ready = newest_t if flush else np.maximum(self._newest.min(axis=1), newest_t - self.stale_ns - 1)
        due = np.flatnonzero(live & (last_ready >= nxt))
        if due.size == 0:
            return {}
        n_frames = (last_ready[due] - nxt[due]) // self.step_ns + 1  # [M]
        G = int(n_frames.max())
        g = nxt[due, None] + np.arange(G, dtype=np.int64)[None] * self.step_ns  # [M, G]
        valid = np.arange(G)[None] < n_frames[:, None]
        self._next[due] = g[np.arange(due.size), n_frames - 1] + self.step_ns
        q, sig, acc, stale = self._sample(due, g)
        self._drop_before(due, g[np.arange(due.size), n_frames - 1])
        have_acc = np.any(np.isfinite(acc) & valid[..., None, None], axis=(1, 2, 3))
        cals = [self._cal[i] for i in due]
        offsets, drift_events = drift_update_bank(
            self._drift, due, self.drift_params, cals, g, valid, q, acc, have_acc, ~stale
        )
        qsfs = self._drift.q_segment_from_sensor[due][:, None]
        seg = rot.mul(rot.mul(offsets, q), rot.conj(qsfs))
        out: dict[Hashable, SegmentBlock] = {}
        for m, i in enumerate(due):
            n = int(n_frames[m])
            cal = cals[m]
            ev = self._events.pop(i, []) + [e.to_dict() for e in drift_events[m]]
            out[self._keys[i]] = SegmentBlock(
                g[m, :n], cal.segments, cal.sensors, seg[m, :n], sig[m, :n], stale[m, :n], ev, acc[m, :n]
            )
        return out

    def _sample(self, rows: np.ndarray, g: np.ndarray):
        """The buffers of subjects ``rows`` [M] at grid times g [M, G]: (q [M, G, S, 4], sigma [M, G, S],
        acc [M, G, S, 3], stale [M, G, S]), by the tracker's rules."""
        Tb = self._t[rows]  # [M, S, L]
        cnt = self._cnt[rows]  # [M, S]
        L = Tb.shape[2]
        valid_L = np.arange(L)[None, None] < cnt[..., None]
        # first sample after g: samples are sorted and left-aligned, so count those at or before g
        J = np.sum(valid_L[:, None] & (Tb[:, None] <= g[:, :, None, None]), axis=-1)  # [M, G, S]
        empty = (cnt == 0)[:, None]
        N = np.maximum(cnt, 1)[:, None]
        lo = np.clip(J - 1, 0, N - 1)
        hi = np.clip(J, 0, N - 1)
        m = rows[:, None, None]
        s = np.arange(len(self.sensors))[None, None]
        gg = g[..., None]
        T_lo = np.where(empty, gg, self._t[m, s, lo])
        T_hi = np.where(empty, gg, self._t[m, s, hi])
        e4 = empty[..., None]
        Q_lo = np.where(e4, rot.IDENTITY, self._q[m, s, lo])
        Q_hi = np.where(e4, rot.IDENTITY, self._q[m, s, hi])
        SIG_lo = np.where(empty, 0.0, self._sig[m, s, lo])
        SIG_hi = np.where(empty, 0.0, self._sig[m, s, hi])
        ACC_lo = np.where(e4, 0.0, self._acc[m, s, lo])
        ACC_hi = np.where(e4, 0.0, self._acc[m, s, hi])
        return interpolate(gg, J, N, T_lo, T_hi, Q_lo, Q_hi, SIG_lo, SIG_hi, ACC_lo, ACC_hi, empty, self.stale_ns)

    def _drop_before(self, rows: np.ndarray, g_last: np.ndarray) -> None:
        """Per buffer of subjects ``rows``: keep the last sample at or before g_last [M] and everything after."""
        Tb = self._t[rows]
        cnt = self._cnt[rows]
        L = Tb.shape[2]
        valid_L = np.arange(L)[None, None] < cnt[..., None]
        k = np.sum(valid_L & (Tb <= g_last[:, None, None]), axis=-1) - 1  # [M, S]
        k = np.maximum(k, 0)
        if not k.any():
            return
        idx = np.minimum(k[..., None] + np.arange(L)[None, None], L - 1)  # [M, S, L]
        m = rows[:, None, None]
        s = np.arange(len(self.sensors))[None, :, None]
        self._t[rows] = self._t[m, s, idx]
        self._q[rows] = self._q[m, s, idx]
        self._sig[rows] = self._sig[m, s, idx]
        self._acc[rows] = self._acc[m, s, idx]
        self._cnt[rows] = cnt - k
