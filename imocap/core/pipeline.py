"""The whole chain on files: raw IMU recording → fusion → anatomy → pose (``imocap pipeline run``).

The same core functions the services run, one after the other: :func:`imocap.core.fusion.run.run_recording`
(EKF#2, as the fusion service), :func:`imocap.core.anatomy.offline.run_anatomy` (sensor-to-segment
calibration on the I-pose, drift correction, 60 Hz grid, as the anatomy service) and the pose model's
offline (bidirectional, whole sequence) or online (sliding window, as the pose service) estimate of
:mod:`imocap.core.pose.online`. The model itself is **injected** (``estimate``, an
:data:`imocap.core.pose.online.Estimator`), because core may not import onnxruntime: the CLI and the
bench build it from :class:`imocap.runtime.pose_model.PoseModel`.

An orientation-level recording (sensor orientations already fused, e.g. an MVNX import) enters at the
anatomy stage: pass ``q_world_from_sensor`` instead of a Recording.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from imocap.core import rotations as rot
from imocap.core.anatomy.offline import OfflineResult, run_anatomy
from imocap.core.anatomy.timeline import resample
from imocap.core.fusion.run import FusionResult, run_recording
from imocap.core.pose.online import Estimator, OnlineScheduler, PoseFrames, WindowParams, offline_frames
from imocap.core.pose.uncertainty import McStream
from imocap.core.recording import Recording


@dataclass(frozen=True)
class PipelineParams:
    """How to run the chain.

    rate_hz: segment grid and pose rate (Hz; the model's training rate unless an ablation asks
    otherwise); method: "static" (I-pose) or "functional" (I-pose + movements, needs ``windows_s``);
    window_s: I-pose (start, end) s from the first sample (None: the first still second found);
    windows_s: functional windows {name: (start, end) s}, 'i_pose' among them; filter: fusion filter
    ("ekf2", "ekf1", "madgwick"); drift: anatomy drift correction on; mode: "offline" (whole sequence,
    both directions) or "online" (the service's sliding window, ``window``); kind: the model's input
    kind (features.INPUT_KINDS).
    """

    rate_hz: float = 60.0
    method: str = "static"
    window_s: tuple[float, float] | None = None
    windows_s: Mapping[str, tuple[float, float]] | None = None
    filter: str = "ekf2"
    drift: bool = True
    mode: str = "offline"
    window: WindowParams = WindowParams(hop=5)
    kind: str = "6param"


@dataclass
class PipelineResult:
    """fusion: None for an orientation-level input; anatomy: calibration, segments, joints, I-pose window
    (sample range of the input); pose: one PoseFrames frame per grid frame; t_in_ns: the input's sample
    times [T] int64 ns."""

    fusion: FusionResult | None
    anatomy: OfflineResult
    pose: PoseFrames
    t_in_ns: np.ndarray

    @property
    def calibration_end_ns(self) -> int:
        """Hub time (ns) of the last sample of the calibration window: frames after it are tracked."""
        return int(self.t_in_ns[self.anatomy.window[1] - 1])


def estimate_pose(
    t_ns: np.ndarray,
    q_world_from_segment: np.ndarray,
    sensors,
    estimate: Estimator,
    params: PipelineParams,
    stale: np.ndarray | None = None,
    sigma: np.ndarray | None = None,
    subject: str = "file",
    online: Estimator | McStream | None = None,
) -> PoseFrames:
    """Pose of every frame of segments q [T, K, 4] of ``sensors`` at ``params.rate_hz``, offline or online.

    estimate: the window engine (offline mode, and online mode unless ``online`` is given); online: the
    online scheduler's engine (imocap.runtime.pose_model.engine: the streaming graph or the window)."""
    if params.mode == "offline":
        return offline_frames(
            subject, t_ns, q_world_from_segment, sensors, estimate,
            kind=params.kind, rate_hz=params.rate_hz, stale=stale, sigma=sigma,
        )  # fmt: skip
    if params.mode != "online":
        raise ValueError(f"pipeline: mode {params.mode!r} is not 'offline' or 'online'")
    sched = OnlineScheduler(online or estimate, params.window, kind=params.kind, rate_hz=params.rate_hz)
    sched.push(subject, t_ns, q_world_from_segment, sensors, stale=stale, sigma=sigma)
    parts = [p for p in (sched.step().get(subject), sched.flush(subject)) if p is not None]
    return PoseFrames.concat(parts)


def run_pipeline(
    estimate: Estimator,
    params: PipelineParams = PipelineParams(),
    *,
    recording: Recording | None = None,
    t_ns: np.ndarray | None = None,
    sensors: list[str] | None = None,
    q_world_from_sensor: np.ndarray | None = None,
    cov: np.ndarray | None = None,
    acc: np.ndarray | None = None,
    fusion_calibration=None,
    progress: Callable[[str], None] | None = None,
    online: Estimator | McStream | None = None,
) -> PipelineResult:
    """Run fusion (when given a raw ``recording``) → anatomy → pose.

    Raw: recording (acc, gyr, mag; its t_ns and sensors); fusion_calibration: the sensor calibration
    (a {sensor: SensorCalibration} or a calibration JSON path; None: the identity, as an uncalibrated
    hub). Orientation level: t_ns [T] int64 ns, sensors [S], q_world_from_sensor [T, S, 4] ENU, optional
    cov [T, S, 3, 3] rad² and acc [T, S, 3] m/s² (drift detection); online: the online mode's engine (default
    ``estimate``, see :func:`estimate_pose`). Raises CalibrationRejected (no usable I-pose), FeatureError (a sensor
    the model needs is missing) or ValueError.
    """
    say = progress or (lambda s: None)
    fused = None
    if recording is not None:
        say("fusion")
        fused = run_recording(recording, filter=params.filter, calibration=fusion_calibration)
        t_ns, sensors = recording.t_ns, list(recording.sensors)
        q_world_from_sensor, cov, acc = fused.q_world_from_sensor, fused.cov, recording.acc
    elif t_ns is None or sensors is None or q_world_from_sensor is None:
        raise ValueError("pipeline: give a raw recording, or t_ns, sensors and q_world_from_sensor")
    from imocap.core.anatomy.drift import DriftParams

    say("anatomy")
    an = run_anatomy(
        np.asarray(t_ns, dtype=np.int64), list(sensors), q_world_from_sensor, cov, acc=acc,
        rate_hz=params.rate_hz, method=params.method, window_s=params.window_s, windows_s=params.windows_s,
        drift_params=DriftParams(enabled=params.drift),
    )  # fmt: skip
    say("pose")
    b = an.block
    frames = estimate_pose(
        b.t_ns, b.q_world_from_segment, list(b.sensors), estimate, params, b.stale, b.sigma, online=online
    )
    return PipelineResult(fused, an, frames, np.asarray(t_ns, dtype=np.int64))


def truth_on_grid(t_ns: np.ndarray, truth_joint_rotvec: np.ndarray, grid_ns: np.ndarray) -> np.ndarray:
    """[G, 24, 3] rad: true joint exp-maps [T, 24, 3] at sample times t_ns [T], slerped to grid_ns [G]
    (NaN outside the samples)."""
    q = rot.from_rotvec(np.asarray(truth_joint_rotvec, dtype=float))
    return rot.as_rotvec(resample(np.asarray(t_ns, dtype=np.int64), q, np.asarray(grid_ns, dtype=np.int64)))
