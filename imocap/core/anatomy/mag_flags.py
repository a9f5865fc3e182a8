"""Fusion's "magnetometer disturbed" flag carried onto the segment grid (SegmentFrames.mag_disturbed).

Fusion sets :attr:`~imocap.core.fusion.flags.Flag.MAG_DISTURBED` on a sensor's sample when the field was
rejected by its norm/dip gate or down-weighted; the heading then runs on the gyroscope and drifts. The pose
service switches a subject to the magnetometer-free model while its segments carry the bit
(services/pose/README.md). The rule here is **sample and hold**: a segment frame at grid time g is
disturbed where its sensor's latest sample at or before g has the bit (False before the sensor's first
sample). Only MAG_DISTURBED counts: HEADING_GYRO_ONLY is also set between the samples of a magnetometer
slower than the gyroscope, and MAG_INVALID on sensors without one.

:class:`MagFlagHold` is the streaming form (the anatomy service, one per subject), :func:`mag_disturbed_on_grid`
the batch form (files, ``imocap pipeline run``, the bench); both give the same bits.
"""

from __future__ import annotations

import numpy as np

from imocap.core.fusion.flags import Flag

_BIT = int(Flag.MAG_DISTURBED)


def _held(t: np.ndarray, bit: np.ndarray, g: np.ndarray) -> np.ndarray:
    """bool [G]: ``bit`` of the latest sample (times t [n], sorted) at or before each grid time g [G]."""
    k = np.searchsorted(t, g, side="right") - 1
    return np.where(k >= 0, bit[np.maximum(k, 0)], False) if t.size else np.zeros(g.shape, bool)


def mag_disturbed_on_grid(t_ns: np.ndarray, flags: np.ndarray, grid_ns: np.ndarray) -> np.ndarray:
    """bool [G, S]: MAG_DISTURBED of each sensor's latest sample at or before each grid time.

    t_ns: [T] int64 sample times (increasing); flags: [T, S] fusion flags (uint16); grid_ns: [G] int64."""
    t = np.asarray(t_ns, dtype=np.int64)
    bits = (np.asarray(flags).astype(np.int64) & _BIT) != 0
    if bits.ndim != 2 or bits.shape[0] != t.shape[0]:
        raise ValueError(f"mag flags: flags have shape {np.shape(flags)}, expected [{t.shape[0]}, S]")
    g = np.asarray(grid_ns, dtype=np.int64)
    return np.stack([_held(t, bits[:, s], g) for s in range(bits.shape[1])], axis=-1).reshape(g.shape[0], -1)


class MagFlagHold:
    """One subject's sensors' MAG_DISTURBED bits as they arrive; :meth:`on_grid` reads them at grid times.

    sensors: [S] the sensor names (the calibration's order, as SegmentFrames.sensors). Samples of other
    sensors, or not after a sensor's newest one, are ignored (the tracker drops those too)."""

    def __init__(self, sensors) -> None:
        self.sensors = tuple(str(s) for s in sensors)
        self._t = {s: np.zeros(0, np.int64) for s in self.sensors}
        self._bit = {s: np.zeros(0, bool) for s in self.sensors}

    def push(self, sensor: str, t_ns, flags) -> None:
        """Samples t_ns [N] int64 of ``sensor`` with their fusion flags [N] (None: no flags, never disturbed)."""
        if sensor not in self._t:
            return
        t = np.atleast_1d(np.asarray(t_ns, dtype=np.int64))
        bit = np.zeros(t.shape, bool) if flags is None else (np.asarray(flags).astype(np.int64) & _BIT) != 0
        old = self._t[sensor]
        last = old[-1] if old.size else np.iinfo(np.int64).min
        keep = t > np.maximum.accumulate(np.concatenate([[last], t[:-1]]))
        self._t[sensor] = np.concatenate([old, t[keep]])
        self._bit[sensor] = np.concatenate([self._bit[sensor], bit.reshape(t.shape)[keep]])

    def on_grid(self, grid_ns) -> np.ndarray:
        """bool [G, S] at grid times grid_ns [G] (increasing); samples no later frame can need are dropped."""
        g = np.asarray(grid_ns, dtype=np.int64)
        out = np.zeros((g.shape[0], len(self.sensors)), bool)
        for i, s in enumerate(self.sensors):
            t, bit = self._t[s], self._bit[s]
            out[:, i] = _held(t, bit, g)
            if g.size and t.size:  # keep the last sample at or before the last grid time, and everything after
                k = max(int(np.searchsorted(t, g[-1], side="right")) - 1, 0)
                self._t[s], self._bit[s] = t[k:], bit[k:]
        return out
