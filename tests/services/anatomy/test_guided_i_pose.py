"""The automatic calibration of the demo's subject, as the anatomy service runs it (services/anatomy/guided.py):
the hub simulator's clinic_session with every sensor error, fused by EKF#2 (what fusion publishes), pushed in
20-ms chunks and captured every tick. Standing still in the I-pose, the first capture is accepted; while the
subject moves, nothing is captured; a window that moved is refused by the calibration itself."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from imocap.core import rotations as rot
from imocap.core.anatomy.calibration import CalibrationRejected, StaticCalibrationParams, calibrate_static
from imocap.core.anatomy.capture import CaptureParams
from imocap.core.body.sites import SENSOR_NAMES
from imocap.core.fusion.run import run_filter
from services.anatomy.guided import Guided

RATE = 1000.0  # Hz, the demo's hub rate
I_POSE_S = 5.0  # s, the clinic_session's I-pose (its first part)
CHUNK = 20  # samples a tick (the service's tick is 20 ms)


@lru_cache(maxsize=1)
def fused_session():
    """(t_ns [T], {sensor: (q [T, 4], flags [T])}): 13 s of the demo's subject (hub-sim's seed 0, all errors)."""
    from imocap.core.sim import synthesize_recording

    rec = synthesize_recording("clinic_session", I_POSE_S + 8.0, RATE, seed=0)
    out = {}
    for k, s in enumerate(rec.sensors):
        r = run_filter(rec.acc[:, k], rec.gyr[:, k], rec.mag[:, k], RATE, t_ns=rec.t_ns)
        out[s] = (r.q_world_from_sensor, r.flags.astype(np.uint32))
    return rec.t_ns, out


def guided() -> Guided:
    sensors = tuple(SENSOR_NAMES)
    g = Guided(sensors, lambda w: calibrate_static(w.q_world_from_sensor, sensors, t_ns=w.t_ns))
    g.start()
    return g


def run_ticks(g: Guided, start_s: float, stop_s: float) -> float | None:
    """Push the fused stream from start_s to stop_s (s) tick by tick, capturing after each; the time (s) of the
    capture, or None."""
    t_ns, fused = fused_session()
    for i in range(int(start_s * RATE), int(stop_s * RATE), CHUNK):
        for s, (q, flags) in fused.items():
            g.push(s, t_ns[i : i + CHUNK], q[i : i + CHUNK], flags[i : i + CHUNK])
        g.capture()
        if g.state == "captured":
            return float(t_ns[i + CHUNK - 1]) * 1e-9
    return None


def test_the_first_i_pose_capture_is_accepted_when_the_subject_stands_still():
    g = guided()
    at = run_ticks(g, 0.0, I_POSE_S)
    assert at is not None and g.rejections == 0, g.status()
    assert at < I_POSE_S  # the I-pose itself, once the filters have converged (~1.1 s) and 1.5 s passed
    spreads = [v for k, v in g.status()["quality"].items() if k.startswith("motion_deg.")]
    assert len(spreads) == 6 and max(spreads) < 1.0, g.status()


def test_a_moving_subject_is_not_captured():
    g = guided()
    assert run_ticks(g, I_POSE_S + 0.5, I_POSE_S + 7.0) is None, g.status()  # walking
    assert g.state == "waiting" and g.message.startswith("not still yet"), g.status()


def test_the_capture_takes_no_window_the_calibration_refuses_for_motion():
    """The capture's stillness limit is the calibration's own, so a window still enough to be captured is never
    refused for having moved. Before, 2.5° against 2.0°: the demo's subject, calibrating after its I-pose, was
    told "the right_lower_leg sensor moved … 2.4°" and its buffer cleared."""
    assert CaptureParams().max_spread_deg == StaticCalibrationParams().max_motion_deg
    t_ns, fused = fused_session()
    sensors = tuple(SENSOR_NAMES)
    a, b = int(2.0 * RATE), int(3.5 * RATE)  # 1.5 s of the I-pose, the filters converged
    q = np.stack([fused[s][0][a:b] for s in sensors], axis=1)
    k = sensors.index("right_lower_leg")
    turn = np.linspace(0.0, np.deg2rad(2.3), b - a)[:, None] * np.array([1.0, 0.0, 0.0])
    q[:, k] = rot.mul(rot.from_rotvec(turn), q[:, k])  # the leg turns 2.3° while the rest stands still
    with pytest.raises(CalibrationRejected, match="the right_lower_leg sensor moved during the I-pose"):
        calibrate_static(q, sensors, t_ns=t_ns[a:b])
    g = guided()
    for s in sensors:
        g.push(s, t_ns[a:b], q[:, sensors.index(s)], fused[s][1][a:b])
    g.capture()
    assert g.state == "waiting" and g.rejections == 0 and g.message.startswith("not still yet"), g.status()
