"""Capturing the I-pose from streaming sensor orientations: keep the last seconds, find a still window.

The live calibration (guided over the bus, or automatic in the demo) needs a window in which the
subject stood still in the I-pose, with every sensor's filter past its start-up. :class:`CaptureBuffer`
keeps each sensor's recent orientations and fusion flags; :meth:`CaptureBuffer.still_window` returns the
newest ``still_s`` of them on a common time grid when every sensor stayed within ``max_spread_deg`` of its
own window mean and none was still converging. Whether that still pose is a good I-pose is then for
:func:`imocap.core.anatomy.calibration.calibrate_static` to judge (it refuses a bad one with a sentence).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from imocap.core.anatomy.calibration import StaticCalibrationParams
from imocap.core.anatomy.stillness import spread_deg
from imocap.core.fusion.flags import Flag


@dataclass(frozen=True)
class CaptureParams:
    """still_s: s, length of the still window used as the I-pose; max_spread_deg: deg, largest spread of a
    sensor's orientations in the window (:func:`~imocap.core.anatomy.stillness.spread_deg`; postural sway in a
    quiet stance is ~1°), by default the static calibration's own limit, so that a window taken as still is
    never refused for motion (it was 2.5° against the calibration's 2.0°: a still window of 2.0–2.5° was
    captured, refused and the buffer cleared); rate_hz: Hz, grid of the returned window; keep_s: s of history
    kept per sensor."""

    still_s: float = 1.5
    max_spread_deg: float = StaticCalibrationParams.max_motion_deg
    rate_hz: float = 60.0
    keep_s: float = 6.0


@dataclass
class StillWindow:
    """A captured window: t_ns [T] int64 grid; q_world_from_sensor [T, S, 4]; spread_deg [S] per sensor."""

    t_ns: np.ndarray
    q_world_from_sensor: np.ndarray
    spread_deg: np.ndarray


class CaptureBuffer:
    """Recent orientations of the sensors ``sensors`` (names, in the calibration's order)."""

    def __init__(self, sensors, params: CaptureParams = CaptureParams()) -> None:
        self.sensors = tuple(sensors)
        self.params = params
        self._t: dict[str, deque] = {s: deque() for s in self.sensors}
        self._q: dict[str, deque] = {s: deque() for s in self.sensors}
        self._ok: dict[str, deque] = {s: deque() for s in self.sensors}

    def push(self, sensor: str, t_ns: np.ndarray, q_world_from_sensor: np.ndarray, flags: np.ndarray | None) -> None:
        """Add samples of one sensor: t_ns [N] int64, q [N, 4], flags [N] OrientationFlag bits (None: none)."""
        if sensor not in self._t:
            return
        t = np.asarray(t_ns, dtype=np.int64)
        fl = np.zeros(t.shape, np.uint32) if flags is None else np.asarray(flags, dtype=np.uint32)
        ok = (fl & np.uint32(Flag.CONVERGING)) == 0
        qs = np.asarray(q_world_from_sensor, dtype=float)
        last = self._t[sensor][-1] if self._t[sensor] else np.iinfo(np.int64).min
        keep = t > np.maximum.accumulate(np.concatenate([[last], t]))[:-1]  # out of order or repeated: dropped
        self._t[sensor].extend(t[keep].tolist())
        self._q[sensor].extend(qs[keep])
        self._ok[sensor].extend(ok[keep].tolist())
        horizon = self._t[sensor][-1] - int(self.params.keep_s * 1e9) if self._t[sensor] else 0
        while self._t[sensor] and self._t[sensor][0] < horizon:
            for d in (self._t, self._q, self._ok):
                d[sensor].popleft()

    def clear(self) -> None:
        for d in (self._t, self._q, self._ok):
            for v in d.values():
                v.clear()

    def still_window(self) -> StillWindow | None:
        """The newest still window of every sensor, or None (a sensor missing, moving or converging)."""
        p = self.params
        if any(not self._t[s] for s in self.sensors):
            return None
        end = min(self._t[s][-1] for s in self.sensors)
        n = int(round(p.still_s * p.rate_hz))
        grid = end - np.round(np.arange(n)[::-1] * 1e9 / p.rate_hz).astype(np.int64)
        qs, spreads = [], []
        for s in self.sensors:
            t = np.fromiter(self._t[s], np.int64)
            if t[0] > grid[0]:
                return None  # not yet still_s of history
            i = np.clip(np.searchsorted(t, grid), 0, t.size - 1)
            if not all(self._ok[s][k] for k in np.unique(i)):
                return None
            q = np.stack([self._q[s][k] for k in i])
            spread = float(spread_deg(q))
            if spread > p.max_spread_deg:
                return None
            qs.append(q)
            spreads.append(spread)
        return StillWindow(grid, np.stack(qs, axis=1), np.array(spreads))
