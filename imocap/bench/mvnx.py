"""``imocap bench mvnx FILE.mvnx``: our calibration and joint angles on an Xsens recording, against MVN's.

Only runs on real MVNX files (people who own Xsens recordings; none are shipped). The file's 17
sensor orientations (imocap.core.mvnx, ENU) go through our static I-pose calibration (the first still
stretch of ≥ 1 s: start the recording in an N-/I-pose) with the 17 sites of
:data:`imocap.core.mvnx.labels.MVN_SITES`, drift correction on, onto a 60-Hz grid; our ISB joint angles
are compared with MVN's ``jointAngle`` (ISB Z-X-Y) for the joints both define the same way
(:data:`~imocap.core.mvnx.labels.COMPARABLE_JOINTS`), after the calibration window. Reported per joint
and axis (flexion Z, adduction X, rotation Y): RMS of the difference, and the RMS after removing its mean
(a constant offset is a different neutral posture, not tracking error). Sign conventions of the left
side may differ from MVN's (docs/conventions.md): a left joint with an RMS near twice its amplitude is
that, not an error.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from imocap.core.anatomy.calibration import CalibrationRejected
from imocap.core.anatomy.offline import run_anatomy
from imocap.core.mvnx.convert import sensor_arrays
from imocap.core.mvnx.labels import COMPARABLE_JOINTS, MVN_SITES
from imocap.core.mvnx.reader import MvnxError, read_mvnx

AXES = ("Z", "X", "Y")  # ISB Z-X-Y: flexion/extension, ab/adduction, axial rotation


class BenchError(ValueError):
    """The bench cannot run on this file; the message says why."""


def compare(path: str | Path, rate_hz: float = 60.0) -> dict:
    """{joint: {'rms_deg': [3], 'rms_offset_free_deg': [3], 'frames': n}} over Z, X, Y, plus '_window_s'."""
    try:
        m = read_mvnx(path)
    except MvnxError as e:
        raise BenchError(str(e)) from None
    if m.joint_angle_deg is None:
        raise BenchError(f"mvnx: {path} has no <jointAngle>: export it with joint angles to compare")
    a = sensor_arrays(m)
    names = [str(s) for s in a["sensors"]]
    sites = [s for s in MVN_SITES if s.name in names]
    keep = [names.index(s.name) for s in sites]
    try:
        res = run_anatomy(
            a["t_ns"],
            [names[i] for i in keep],
            a["q_world_from_sensor"][:, keep],
            acc=a["acc"][:, keep],
            rate_hz=rate_hz,
            sites=sites,
        )
    except (CalibrationRejected, ValueError) as e:
        raise BenchError(f"mvnx: our calibration refused the recording: {e}") from None
    t_grid = res.block.t_ns
    after = int(a["t_ns"][res.window[1] - 1])
    sel = t_grid > after
    out: dict = {"_window_s": (a["t_ns"][res.window[0]] * 1e-9, after * 1e-9)}
    ours = {j: k for k, j in enumerate(res.joints.joints)}
    for mj, oj in COMPARABLE_JOINTS.items():
        if mj not in m.joints or oj not in ours:
            continue
        ref_xyz = m.joint_angle_deg[:, m.joints.index(mj)]  # x y z of Z-X-Y
        ref_zxy = np.stack([ref_xyz[:, 2], ref_xyz[:, 0], ref_xyz[:, 1]], axis=-1)
        ref = np.stack([np.interp(t_grid, a["t_ns"], ref_zxy[:, i]) for i in range(3)], axis=-1)[sel]
        est = np.rad2deg(res.joints.angles[sel, ours[oj]])
        d = (est - ref + 180.0) % 360.0 - 180.0
        ok = np.all(np.isfinite(d), axis=-1)
        d = d[ok]
        out[oj] = {
            "rms_deg": np.sqrt(np.mean(d**2, axis=0)),
            "rms_offset_free_deg": np.std(d, axis=0),
            "frames": int(ok.sum()),
        }
    return out


def main(path: str | Path) -> dict:
    res = compare(path)
    a, b = res["_window_s"]
    print(f"mvnx {path}: our joint angles vs MVN's (ISB Z-X-Y, deg), I-pose {a:.1f}–{b:.1f} s, frames after it")
    print(f"  {'joint':<13} {'RMS Z':>7} {'X':>7} {'Y':>7}   {'offset-free Z':>13} {'X':>7} {'Y':>7}  frames")
    for j, r in res.items():
        if j.startswith("_"):
            continue
        x, y = r["rms_deg"], r["rms_offset_free_deg"]
        print(f"  {j:<13} {x[0]:7.2f} {x[1]:7.2f} {x[2]:7.2f}   {y[0]:13.2f} {y[1]:7.2f} {y[2]:7.2f}  {r['frames']}")
    return res
