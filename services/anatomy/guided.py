"""The guided calibration of one subject: start → (stand still in the I-pose) → capture → accept, or cancel.

Driven over the bus by the queryable ``mocap/<site>/<person>/anatomy/calibrate`` (services/anatomy/README.md)
or automatically (``auto``: a subject without a stored calibration is captured from its first still
I-pose and accepted at once). The steps hold no bus code, so tests drive them directly:

    g = Guided(sensors, calibrate=lambda w: calibrate_static(w.q_world_from_sensor, sensors, t_ns=w.t_ns))
    g.start();  g.push(sensor, t_ns, q, flags) ...;  g.capture();  cal = g.accept()

States: ``idle`` (nothing asked), ``waiting`` (started; waiting for every sensor to be still in the
I-pose), ``captured`` (a calibration is ready to accept; its quality is in the status), ``accepted``.
A rejected capture stays ``waiting`` with the reason as the message ("the left_wrist sensor moved …").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from imocap.core.anatomy.calibration import AnatomyCalibration, CalibrationRejected
from imocap.core.anatomy.capture import CaptureBuffer, CaptureParams, StillWindow

ACTIONS = ("start", "capture", "status", "accept", "cancel")
IPOSE_HINT = "stand upright and still, arms straight down by the sides, looking ahead (the I-pose)"


class GuidedError(ValueError):
    """An action that does not fit the current state; the message says what to do instead."""


@dataclass
class Guided:
    sensors: tuple[str, ...]
    calibrate: Callable[[StillWindow], AnatomyCalibration]
    params: CaptureParams = CaptureParams()
    state: str = "idle"
    message: str = "no calibration running; send 'start'"
    candidate: AnatomyCalibration | None = None
    rejections: int = 0
    buffer: CaptureBuffer = field(init=False)

    def __post_init__(self) -> None:
        self.sensors = tuple(self.sensors)
        self.buffer = CaptureBuffer(self.sensors, self.params)

    def push(self, sensor, t_ns, q_world_from_sensor, flags) -> None:
        """Feed orientations while a calibration runs (ignored otherwise)."""
        if self.state == "waiting":
            self.buffer.push(sensor, t_ns, q_world_from_sensor, flags)

    def start(self) -> dict:
        self.buffer.clear()
        self.state, self.candidate = "waiting", None
        self.message = f"calibration started: {IPOSE_HINT}"
        return self.status()

    def capture(self, missing: tuple[str, ...] = ()) -> dict:
        """Try to calibrate from the newest still window; ``missing``: sensors not heard from (said so)."""
        if self.state != "waiting":
            raise GuidedError(f"capture needs a started calibration (state is {self.state}); send 'start' first")
        if missing:
            self.message = f"waiting for the sensor(s) {', '.join(missing)}: no orientation from them yet"
            return self.status()
        window = self.buffer.still_window()
        if window is None:
            self.message = f"not still yet: {IPOSE_HINT}"
            return self.status()
        try:
            self.candidate = self.calibrate(window)
        except CalibrationRejected as e:
            self.rejections += 1
            self.buffer.clear()
            self.message = f"calibration refused: {e}"
            return self.status()
        self.state = "captured"
        self.message = "calibration captured: send 'accept' to use it, or 'start' to repeat"
        return self.status()

    def accept(self) -> AnatomyCalibration:
        if self.state != "captured" or self.candidate is None:
            raise GuidedError(f"nothing to accept (state is {self.state}); 'start', then 'capture' first")
        self.state, self.message = "accepted", "calibration accepted"
        self.buffer.clear()
        return self.candidate

    def cancel(self) -> dict:
        self.buffer.clear()
        self.state, self.candidate, self.message = "idle", None, "calibration cancelled"
        return self.status()

    def status(self) -> dict:
        out: dict = {"state": self.state, "message": self.message, "rejections": self.rejections}
        if self.candidate is not None:
            out["method"] = self.candidate.method
            out["quality"] = {k: float(v) for k, v in self.candidate.quality.items()}
        return out
