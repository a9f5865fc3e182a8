"""Fusion's verdict "magnetometer disturbed" carried onto the segment grid (SegmentFrames.mag_disturbed).

A sensor's sample is **disturbed** when fusion flagged it MAG_DISTURBED *and* HEADING_GYRO_ONLY: the field
was rejected (norm/dip gate) and the heading ran on the gyroscope alone, so it drifts. MAG_DISTURBED alone
is not enough: fusion also sets it when it merely down-weights the field, which it does in brisk motion in
a clean field (on the bench's HDM05 clips in a homogeneous field: 0–87 % of a sensor's samples flagged,
none rejected; with magnets near the sensors 42–96 % rejected). A sample flagged MAG_INVALID had no
magnetometer reading (a magnetometer slower than the gyroscope, or none) and gives no verdict: the previous
reading's holds. The pose service switches a subject to the magnetometer-free model while its segments
carry the bit (services/pose/README.md).

The rule on the grid is **sample and hold**: a segment frame at grid time g is disturbed where its sensor's
latest sample with a reading at or before g was disturbed (False before the first one).

:class:`MagFlagHold` is the streaming form (the anatomy service, one per subject), :func:`mag_disturbed_on_grid`
the batch form (files, ``imocap pipeline run``, the bench); both give the same bits.
"""

from __future__ import annotations

import numpy as np

from imocap.core.fusion.flags import Flag

_REJECTED = int(Flag.MAG_DISTURBED | Flag.HEADING_GYRO_ONLY)
_NO_READING = int(Flag.MAG_INVALID)


def _verdicts(flags: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(has a magnetometer reading, disturbed) bool arrays of fusion flags (any shape)."""
    f = np.asarray(flags).astype(np.int64)
    return (f & _NO_READING) == 0, (f & _REJECTED) == _REJECTED


def _held(t: np.ndarray, bit: np.ndarray, g: np.ndarray) -> np.ndarray:
    """bool [G]: ``bit`` of the latest sample (times t [n], sorted) at or before each grid time g [G]."""
    k = np.searchsorted(t, g, side="right") - 1
    return np.where(k >= 0, bit[np.maximum(k, 0)], False) if t.size else np.zeros(g.shape, bool)


def mag_disturbed_on_grid(t_ns: np.ndarray, flags: np.ndarray, grid_ns: np.ndarray) -> np.ndarray:
    """bool [G, S]: each sensor's verdict (module docstring) held from its latest reading at or before each grid time.

    t_ns: [T] int64 sample times (increasing); flags: [T, S] fusion flags (uint16); grid_ns: [G] int64."""
    t = np.asarray(t_ns, dtype=np.int64)
    if np.ndim(flags) != 2 or np.shape(flags)[0] != t.shape[0]:
        raise ValueError(f"mag flags: flags have shape {np.shape(flags)}, expected [{t.shape[0]}, S]")
    reading, bits = _verdicts(flags)
    g = np.asarray(grid_ns, dtype=np.int64)
    cols = [_held(t[reading[:, s]], bits[reading[:, s], s], g) for s in range(bits.shape[1])]
    return np.stack(cols, axis=-1).reshape(g.shape[0], -1)


class MagFlagHold:
    """One subject's sensors' verdicts (module docstring) as they arrive; :meth:`on_grid` reads them at grid times.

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
        reading, bit = (np.ones(t.shape, bool), np.zeros(t.shape, bool)) if flags is None else _verdicts(flags)
        old = self._t[sensor]
        last = old[-1] if old.size else np.iinfo(np.int64).min
        keep = (t > np.maximum.accumulate(np.concatenate([[last], t[:-1]]))) & reading.reshape(t.shape)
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
