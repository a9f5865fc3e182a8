"""Offline anatomy on files: fusion result (+ recording) → calibration → segments (+ joints), and the
error against synthetic truth. The work behind ``imocap anatomy run``."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from imocap.core import rotations as rot
from imocap.core.anatomy.calibration import (
    AnatomyCalibration,
    CalibrationRejected,
    calibrate_functional,
    calibrate_static,
)
from imocap.core.anatomy.drift import DriftParams
from imocap.core.anatomy.joint_angles import JointAngleBlock, joint_angles
from imocap.core.anatomy.stillness import find_still_window
from imocap.core.anatomy.timeline import SegmentBlock, resample, segments_from_orientations
from imocap.core.body.sites import DEFAULT_SITES, SensorSite


@dataclass
class OfflineResult:
    """calibration; block: segments on the grid; joints: joint angles (J may be 0);
    window: (start, stop) sample range of the I-pose used."""

    calibration: AnatomyCalibration
    block: SegmentBlock
    joints: JointAngleBlock
    window: tuple[int, int]


def _frames(t_ns: np.ndarray, start_s: float, end_s: float) -> tuple[int, int]:
    t = (np.asarray(t_ns, dtype=np.int64) - int(t_ns[0])) * 1e-9
    return int(np.searchsorted(t, start_s, side="left")), int(np.searchsorted(t, end_s, side="right"))


def run_anatomy(
    t_ns: np.ndarray,
    sensors: list[str],
    q_world_from_sensor: np.ndarray,
    cov: np.ndarray | None = None,
    *,
    acc: np.ndarray | None = None,
    rate_hz: float = 60.0,
    method: str = "static",
    window_s: tuple[float, float] | None = None,
    windows_s: Mapping[str, tuple[float, float]] | None = None,
    drift_params: DriftParams | None = None,
    convention: str = "ISB",
    sites: Sequence[SensorSite] = DEFAULT_SITES,
) -> OfflineResult:
    """Calibrate and convert a whole fusion result.

        t_ns [T] int64; sensors [S]; q_world_from_sensor [T, S, 4]; cov [T, S, 3, 3] rad² or None; acc
        [T, S, 3] m/s² or None; rate_hz: output grid; method: "static" (I-pose in ``window_s`` = (start,
        end) s from the first sample, default the first still stretch of ≥ 1 s) or "functional" (needs
        ``windows_s``: 'i_pose' and the movements, (start, end) s each); sites: the sensors' sites (static
    method; default our six, imocap.core.mvnx.labels.MVN_SITES for an Xsens suit). Raises CalibrationRejected.
    """
    t = np.asarray(t_ns, dtype=np.int64)
    q = np.asarray(q_world_from_sensor, dtype=float)
    if method == "functional":
        if not windows_s or "i_pose" not in windows_s:
            raise CalibrationRejected("the functional calibration needs the I-pose and movement windows")
        frames = {k: _frames(t, *v) for k, v in windows_s.items()}
        cal = calibrate_functional(q, sensors, frames, t_ns=t, acc=acc)
        win = frames["i_pose"]
    elif method == "static":
        if window_s is not None:
            win = _frames(t, *window_s)
        else:
            found = find_still_window(q, t, min_s=1.0, max_rate=0.1)
            if found is None:
                raise CalibrationRejected("no still stretch of 1 s found for the I-pose: record one at the start")
            win = found
        a, b = win
        cal = calibrate_static(q[a:b], sensors, t_ns=t[a:b], acc=None if acc is None else acc[a:b], sites=sites)
    else:
        raise ValueError(f"anatomy: method {method!r} is not 'static' or 'functional'")
    block = segments_from_orientations(
        cal, t, q, cov, rate_hz, acc=acc, sensors=tuple(sensors), drift_params=drift_params
    )
    joints = joint_angles(block.q_world_from_segment, block.segments, block.sigma, convention)
    return OfflineResult(cal, block, joints, win)


def segment_errors_deg(
    block: SegmentBlock, t_truth_ns: np.ndarray, truth_q_world_from_segment: np.ndarray, after_ns: int
):
    """Per segment (median, RMS) angle (deg) of the block against truth [T, K, 4] (slerped to the grid),
    for frames after ``after_ns`` — world frame and root-relative (heading-free). Returns a dict
    {'world': [K, 2], 'root_relative': [K, 2]}."""
    truth = resample(t_truth_ns, truth_q_world_from_segment, block.t_ns)
    keep = block.t_ns > after_ns
    est, tru = block.q_world_from_segment[keep], truth[keep]
    r = list(block.segments).index("pelvis") if "pelvis" in block.segments else 0
    out = {}
    for name, e, g in (
        ("world", est, tru),
        ("root_relative", rot.mul(rot.conj(est[:, r : r + 1]), est), rot.mul(rot.conj(tru[:, r : r + 1]), tru)),
    ):
        ang = np.rad2deg(rot.angle_between(e, g))
        ok = np.isfinite(ang)
        med = np.array([np.median(ang[ok[:, k], k]) if ok[:, k].any() else np.nan for k in range(ang.shape[1])])
        rms = np.array(
            [np.sqrt(np.mean(ang[ok[:, k], k] ** 2)) if ok[:, k].any() else np.nan for k in range(ang.shape[1])]
        )
        out[name] = np.stack([med, rms], axis=-1)
    return out
