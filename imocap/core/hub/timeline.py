"""Sequence numbers and the hub clock: unwrapping, gaps, duplicates, restarts and clock jumps.

Per frame (in stream order), with ``d = (seq − last_seq) mod 2¹⁶``:

- ``d == 0`` or the frame is at most ``DUPLICATE_WINDOW`` behind: a duplicate (or a late copy);
  dropped and counted.
- ``1 ≤ d < 2¹⁵``: forward; ``d − 1`` frames are missing (a gap), counted. The unwrapped
  sequence advances by ``d``.
- otherwise (far behind), or forward by more than one while the hub clock went back: the hub
  restarted; the unwrapped sequence goes on at last + 1 and the time base is re-anchored on the
  host receive time elapsed.

The hub clock (µs, wraps at 2³²) is unwrapped as a signed 32-bit difference. The frame period is
learnt from consecutive frames (integer µs). A step that is not positive or is off the expected
``period·d`` by more than ``max(period·d / 2, 2 ms)`` is a clock jump: counted, and replaced by the
expected step so that hub time stays continuous and strictly increasing. After
``RELEARN_AFTER`` jumps in a row the period is learnt anew (the hub's rate really changed).

``step`` is the readable reference; ``process`` is the same logic vectorised for the common case
(no anomaly in a chunk) and falls back to ``step`` frame by frame otherwise; a chunk of frames exactly one
period apart, consecutive in sequence, takes a shorter check still (``regular``). A test holds them equal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DUPLICATE_WINDOW = 64
JUMP_FLOOR_US = 2000
RELEARN_AFTER = 16


@dataclass
class TimelineStats:
    duplicates: int = 0
    gap_events: int = 0
    missing_frames: int = 0
    hub_restarts: int = 0
    clock_jumps: int = 0


class Timeline:
    """State of one hub's sequence and clock. See the module docstring for the rules."""

    def __init__(self) -> None:
        self.stats = TimelineStats()
        self._seq: int | None = None  # last raw seq
        self._useq = 0  # last unwrapped seq
        self._time = 0  # last raw time_us
        self._ut = 0  # last unwrapped time, µs
        self._rx = 0  # last receive time, ns
        self._period: int | None = None  # µs per frame
        self._jumps_in_row = 0

    @property
    def period_us(self) -> int | None:
        return self._period

    def step(self, seq: int, time_us: int, rx_ns: int = 0) -> tuple[bool, int, int]:
        """One frame: (keep, unwrapped seq, unwrapped hub time in ns)."""
        st = self.stats
        seq, time_us, rx_ns = int(seq), int(time_us), int(rx_ns)
        if self._seq is None:
            self._seq, self._useq, self._time, self._ut, self._rx = seq, seq, time_us, time_us, rx_ns
            return True, self._useq, self._ut * 1000
        d = (seq - self._seq) & 0xFFFF
        if d == 0 or d > 0xFFFF - DUPLICATE_WINDOW:
            st.duplicates += 1
            return False, self._useq, self._ut * 1000
        dtime = ((time_us - self._time + 0x80000000) & 0xFFFFFFFF) - 0x80000000
        if d >= 0x8000 or (d > 1 and dtime <= 0):  # far behind, or a "gap" while the clock went back
            st.hub_restarts += 1
            if rx_ns and self._rx and rx_ns > self._rx:
                dt = max(1, (rx_ns - self._rx) // 1000)
            else:
                dt = self._period or 1
            self._useq += 1
            self._ut += dt
            self._seq, self._time, self._rx = seq, time_us, rx_ns
            self._jumps_in_row = 0
            return True, self._useq, self._ut * 1000
        if d > 1:
            st.gap_events += 1
            st.missing_frames += d - 1
        if self._period is None:
            if dtime > 0:
                used = dtime
                self._period = dtime // d
                self._jumps_in_row = 0
            else:
                st.clock_jumps += 1
                used = d
                self._jumps_in_row += 1
        else:
            expected = self._period * d
            if dtime <= 0 or abs(dtime - expected) > max(expected // 2, JUMP_FLOOR_US):
                st.clock_jumps += 1
                used = expected
                self._jumps_in_row += 1
                if self._jumps_in_row >= RELEARN_AFTER and dtime > 0:
                    self._period = dtime // d
                    self._jumps_in_row = 0
            else:
                used = dtime
                self._period = dtime // d
                self._jumps_in_row = 0
        self._useq += d
        self._ut += used
        self._seq, self._time, self._rx = seq, time_us, rx_ns
        return True, self._useq, self._ut * 1000

    def process(self, seq, time_us, rx_ns) -> tuple[np.ndarray, ...]:
        """F frames in stream order (seq, time_us, rx_ns [F]: arrays or lists of ints): (keep [F] bool, unwrapped
        seq [F] int64, hub time [F] int64 ns)."""
        F = len(seq)
        regular = self.regular(seq, time_us, rx_ns) if F else None
        if regular is not None:
            return _all_kept(F), *regular
        seq = np.asarray(seq, dtype=np.int64)
        time_us = np.asarray(time_us, dtype=np.int64)
        rx_ns = np.asarray(rx_ns, dtype=np.int64)
        if F and self._seq is not None and self._period is not None and self._jumps_in_row == 0:
            prev_seq = np.concatenate(([self._seq], seq[:-1]))
            d = (seq - prev_seq) & 0xFFFF
            if np.all((d >= 1) & (d < 0x8000)):
                prev_time = np.concatenate(([self._time], time_us[:-1]))
                dtime = ((time_us - prev_time + 0x80000000) & 0xFFFFFFFF) - 0x80000000
                periods = np.concatenate(([self._period], dtime[:-1] // d[:-1]))
                expected = periods * d
                ok = (dtime > 0) & (np.abs(dtime - expected) <= np.maximum(expected // 2, JUMP_FLOOR_US))
                if np.all(ok):
                    gaps = d > 1
                    self.stats.gap_events += int(gaps.sum())
                    self.stats.missing_frames += int((d - 1).sum())
                    useq = self._useq + np.cumsum(d)
                    ut = self._ut + np.cumsum(dtime)
                    self._useq, self._ut = int(useq[-1]), int(ut[-1])
                    self._seq, self._time, self._rx = int(seq[-1]), int(time_us[-1]), int(rx_ns[-1])
                    self._period = int(dtime[-1] // d[-1])
                    return np.ones(F, bool), useq, ut * 1000
        keep = np.empty(F, bool)
        useq = np.empty(F, np.int64)
        t_ns = np.empty(F, np.int64)
        for i in range(F):
            keep[i], useq[i], t_ns[i] = self.step(seq[i], time_us[i], rx_ns[i])
        return keep, useq, t_ns

    def regular(self, seq, time_us, rx_ns) -> tuple[np.ndarray, np.ndarray] | None:
        """``process`` for F ≥ 1 frames that each follow the last by one sequence number and exactly one learnt
        period (a hub on time, the live case): (unwrapped seq, hub time ns), all kept; else None and nothing
        changed. Then ``process``'s forward steps are all d = 1, dtime = period: no gap, no jump, the period
        stays. (Checked on Python ints: for the ~10 frames of a read-batch that is a few µs, a fraction of the
        array operations it replaces.)"""
        period = self._period
        if self._seq is None or period is None or period <= 0 or self._jumps_in_row:
            return None
        s, t = self._seq, self._time
        for got_s, got_t in zip(_ints(seq), _ints(time_us), strict=True):
            s, t = (s + 1) & 0xFFFF, (t + period) & 0xFFFFFFFF
            if got_s != s or got_t != t:
                return None
        F, ut = len(seq), self._ut
        useq = np.arange(self._useq + 1, self._useq + F + 1, dtype=np.int64)
        t_ns = np.arange((ut + period) * 1000, (ut + F * period) * 1000 + 1, period * 1000, dtype=np.int64)
        self._useq += F
        self._ut += F * period
        self._seq, self._time, self._rx = s, t, int(rx_ns[-1])
        return useq, t_ns


_KEPT: dict[int, np.ndarray] = {}


def _all_kept(n: int) -> np.ndarray:
    """[n] bool, all True (read-only, kept per n)."""
    got = _KEPT.get(n)
    if got is None:
        got = np.ones(n, bool)
        got.flags.writeable = False
        if len(_KEPT) < 64:
            _KEPT[n] = got
    return got


def _ints(a) -> list[int]:
    return a.tolist() if isinstance(a, np.ndarray) else a
