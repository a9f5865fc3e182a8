"""When to run a subject on the magnetometer-free model: a per-subject switch with hysteresis.

A subject's frame is *disturbed* when any of the model's six input sensors (the five end segments and the
pelvis) carries SegmentFrames.mag_disturbed (fusion rejected its field, imocap.core.anatomy.mag_flags). Fusion
then runs that sensor's heading on the gyroscope, which drifts; the 6-parameter model reads that yaw, the
3-parameter model (pitch/roll and angular rate) does not.

The switch, in the subject's hub time (t_ns, so that it is the same live, replayed or offline):

* ``full`` → ``mag_free`` once frames have been disturbed without a break for ``enter_ms``;
* ``mag_free`` → ``full`` once frames have been clear without a break for ``leave_s``.

A flicker shorter than ``enter_ms`` never switches, and a clear spell shorter than ``leave_s`` never
switches back, so the mode cannot change more than once per ``min(enter_ms, leave_s)``. The slow return
also covers the heading error that gyro-only fusion left behind: fusion needs a while of good field to
pull it back (its MAG_REF_RESET keeps heading continuous rather than correcting it at once).

Params / state / step, as VQF: :class:`ModeParams` (frozen), :class:`ModeState` (one per subject),
:func:`mode_step` (pure: the new state and the mode after each frame).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

FULL = "full"
MAG_FREE = "mag_free"


@dataclass(frozen=True)
class ModeParams:
    enter_ms: float = 500.0  # disturbed this long without a break → mag_free
    leave_s: float = 3.0  # clear this long without a break → full again

    def __post_init__(self) -> None:
        if self.enter_ms < 0 or self.leave_s < 0:
            raise ValueError(f"mode switch: enter_ms and leave_s must be ≥ 0 (got {self.enter_ms}, {self.leave_s})")


@dataclass(frozen=True)
class ModeState:
    mag_free: bool = False
    run_start_ns: int | None = None  # first frame of the current run that argues for switching (None: no run)


def mode_step(params: ModeParams, state: ModeState, t_ns, disturbed) -> tuple[ModeState, np.ndarray]:
    """Advance over T frames: t_ns [T] int64 (increasing), disturbed bool [T].

    Returns (the state after the last frame, bool [T]: mag_free after each frame)."""
    t = np.asarray(t_ns, dtype=np.int64).reshape(-1)
    d = np.asarray(disturbed, dtype=bool).reshape(t.shape)
    enter_ns, leave_ns = int(params.enter_ms * 1e6), int(params.leave_s * 1e9)
    out = np.zeros(t.shape, bool)
    mag_free, start = state.mag_free, state.run_start_ns
    for i in range(t.size):
        against = bool(d[i]) != mag_free  # this frame argues for the other mode
        if not against:
            start = None
        else:
            start = int(t[i]) if start is None else start
            if int(t[i]) - start >= (leave_ns if mag_free else enter_ns):
                mag_free, start = not mag_free, None
        out[i] = mag_free
    return replace(state, mag_free=mag_free, run_start_ns=start), out


def disturbed_frames(n_frames: int, mag_disturbed, sensors, input_sensors) -> np.ndarray:
    """bool [T]: any of ``input_sensors`` (names) disturbed in mag_disturbed [T, K] of ``sensors`` [K]
    (None: no bits, an older producer: never disturbed). Sensors the frames do not have are ignored."""
    if mag_disturbed is None:
        return np.zeros(n_frames, bool)
    names = [str(s) for s in sensors]
    cols = [names.index(s) for s in input_sensors if s in names]
    return np.asarray(mag_disturbed, dtype=bool).reshape(n_frames, len(names))[:, cols].any(axis=1)
