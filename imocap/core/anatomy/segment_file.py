"""The segment file (npz) written by ``imocap anatomy run``; documented in docs/formats.md.

| key | dtype, shape | unit | meaning |
|---|---|---|---|
| ``format_version`` | int64 [] | — | 1 |
| ``t_ns`` | int64 [T] | ns | hub time of each grid frame (multiples of round(1e9/rate)) |
| ``rate_hz`` | float64 [] | Hz | grid rate |
| ``segments`` | str [K] | — | SMPL joint that rotates each segment |
| ``sensors`` | str [K] | — | sensor on each segment |
| ``q_world_from_segment`` | float64 [T, K, 4] | — | ENU, [w, x, y, z] |
| ``sigma`` | float64 [T, K] | rad | 1-σ orientation error (√ largest covariance eigenvalue; NaN unknown) |
| ``stale`` | bool [T, K] | — | the sensor had no fresh data at that frame |
| ``calibration_json`` | str [] | — | the AnatomyCalibration used (``to_json``) |
| ``events_json`` | str [] | — | list of events (drift corrections, time jumps) |
| ``joints``, ``joint_sequences`` | str [J] | — | adjacent pairs present and their Euler sequence (absent when J = 0) |
| ``joint_convention`` | str [] | — | "ISB" or "XYZ" |
| ``joint_angles`` | float64 [T, J, 3] | rad | angles in each sequence's order |
| ``joint_sigma`` | float64 [T, J, 3] | rad | 1-σ per angle |
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from imocap.core.anatomy.calibration import AnatomyCalibration
from imocap.core.anatomy.joint_angles import JointAngleBlock
from imocap.core.anatomy.timeline import SegmentBlock

FORMAT_VERSION = 1


def save_segments(
    path: str | Path,
    block: SegmentBlock,
    rate_hz: float,
    calibration: AnatomyCalibration,
    joints: JointAngleBlock | None = None,
) -> Path:
    """Write ``block`` (and joint angles when J > 0) as a compressed npz; returns the path."""
    path = Path(path)
    arrays = {
        "format_version": np.int64(FORMAT_VERSION),
        "t_ns": block.t_ns.astype(np.int64),
        "rate_hz": np.float64(rate_hz),
        "segments": np.array(block.segments),
        "sensors": np.array(block.sensors),
        "q_world_from_segment": block.q_world_from_segment,
        "sigma": block.sigma,
        "stale": block.stale,
        "calibration_json": np.array(json.dumps(calibration.to_json())),
        "events_json": np.array(json.dumps(block.events)),
    }
    if joints is not None and joints.joints:
        arrays.update(
            joints=np.array(joints.joints),
            joint_sequences=np.array(joints.sequences),
            joint_convention=np.array(joints.convention),
            joint_angles=joints.angles,
        )
        if joints.sigma is not None:
            arrays["joint_sigma"] = joints.sigma
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as f:
        np.savez_compressed(f, **arrays)
    return path


def load_segments(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of a segment file by key (ValueError for a missing key or another version)."""
    with np.load(Path(path), allow_pickle=False) as d:
        out = {k: d[k] for k in d.files}
    for k in ("t_ns", "segments", "q_world_from_segment", "sigma", "stale"):
        if k not in out:
            raise ValueError(f"anatomy: {path} is not a segment file (no '{k}')")
    if int(out.get("format_version", FORMAT_VERSION)) != FORMAT_VERSION:
        raise ValueError(f"anatomy: {path} has segment-file version {int(out['format_version'])}, expected 1")
    return out
