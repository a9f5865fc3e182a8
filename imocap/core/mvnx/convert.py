"""MVN's data → our files: the orientation-level recording (what fusion would give) and the reference.

Orientation recording (``orientations.npz``, accepted by ``imocap anatomy run --input`` and the pose
pipeline in place of a fusion result): t_ns [T] int64 (ms of MVN's ``time`` × 10⁶, from the first frame);
sensors [S] our names; q_world_from_sensor [T, S, 4] ENU (``Q_ENU_FROM_MVN ⊗ q_mvn_from_sensor``);
gyr [T, S, 3] rad/s in the sensor frame, from consecutive orientations (``rotations.relative_rate``;
MVN's own ``sensorAngularVelocity``, when exported, is kept as stored in the 17-sensor file); acc
[T, S, 3] m/s² specific force in the sensor frame (+9.81 up at rest: MVN's free acceleration plus
gravity, rotated into the sensor). ``orientations.npz`` has the six of our sites MVN has; the same
for all 17 sensors is ``sensors17.npz``.

Reference (``mvn_reference.npz``): t_ns; segments [K] MVN labels; smpl_segments [K] the SMPL joint of
each (labels.SEGMENTS); q_world_from_segment [T, K, 4] ENU; joints [J] MVN labels; joint_angle_deg
[T, J, 3] MVN's jointAngle (ISB Z-X-Y, stored x y z, deg; absent when the file has none).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.sites import SENSOR_NAMES
from imocap.core.mvnx.labels import GRAVITY, OUR_SENSOR, Q_ENU_FROM_MVN, SMPL_OF_SEGMENT
from imocap.core.mvnx.reader import MvnxData, MvnxError


def sensor_arrays(m: MvnxData) -> dict[str, np.ndarray]:
    """All sensors in our frames: t_ns, sensors (ours; 'mvn_<label>' for a location we have no name for),
    mvn_sensors, q_world_from_sensor ENU, gyr rad/s and acc m/s² in the sensor frame (module docstring)."""
    q_mvn = rot.normalize(m.q_mvn_from_sensor)
    q = rot.mul(Q_ENU_FROM_MVN, q_mvn)
    T, S = q.shape[:2]
    gyr = np.zeros((T, S, 3))
    if T > 1:
        dt = np.diff(m.t_ns).astype(float) * 1e-9
        w = rot.relative_rate(q[:-1], q[1:], dt[:, None])  # body-frame rate between frames
        gyr[1:] = w
        gyr[0] = w[0]
    f_mvn = m.sensor_free_acc + np.array([0.0, 0.0, GRAVITY])
    acc = rot.rotate(rot.conj(q_mvn), f_mvn)
    out = {
        "t_ns": m.t_ns,
        "sensors": np.array([OUR_SENSOR.get(s, f"mvn_{s}") for s in m.sensors]),
        "mvn_sensors": np.array(m.sensors),
        "q_world_from_sensor": q,
        "gyr": gyr,
        "acc": acc,
    }
    if m.sensor_angular_velocity is not None:
        out["mvn_sensor_angular_velocity"] = m.sensor_angular_velocity
    return out


def six_sensors(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The arrays of :func:`sensor_arrays` for our six sites only, in our order (MvnxError if one is missing)."""
    names = [str(s) for s in arrays["sensors"]]
    missing = [s for s in SENSOR_NAMES if s not in names]
    if missing:
        raise MvnxError(
            f"mvnx: the recording has no sensor for our site(s) {', '.join(missing)} "
            f"(it has {', '.join(str(s) for s in arrays['mvn_sensors'])}); anatomy and pose need all six"
        )
    idx = [names.index(s) for s in SENSOR_NAMES]
    out = {k: v for k, v in arrays.items() if k == "t_ns"}
    out["sensors"] = np.array(SENSOR_NAMES)
    out["mvn_sensors"] = arrays["mvn_sensors"][idx]
    for k in ("q_world_from_sensor", "gyr", "acc"):
        out[k] = arrays[k][:, idx]
    return out


def reference_arrays(m: MvnxData) -> dict[str, np.ndarray]:
    """MVN's own segment orientations (ENU) and joint angles: the reference file's arrays."""
    out = {
        "t_ns": m.t_ns,
        "segments": np.array(m.segments),
        "smpl_segments": np.array([SMPL_OF_SEGMENT.get(s, "") for s in m.segments]),
        "q_world_from_segment": rot.mul(Q_ENU_FROM_MVN, rot.normalize(m.q_mvn_from_segment)),
        "joints": np.array(m.joints),
        "frame_rate_hz": np.array(m.frame_rate),
        "mvnx_version": np.array(m.version),
    }
    if m.joint_angle_deg is not None:
        out["joint_angle_deg"] = m.joint_angle_deg
    return out


def import_mvnx(m: MvnxData, out_dir: str | Path) -> dict[str, Path]:
    """Write orientations.npz (six sites; skipped with a note if the suit lacks one), sensors17.npz and
    mvn_reference.npz into ``out_dir``. Returns {name: path} of what was written, plus 'note' if any."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    arrays = sensor_arrays(m)
    written: dict[str, Path] = {}
    np.savez_compressed(out_dir / "sensors17.npz", **arrays)
    written["sensors17"] = out_dir / "sensors17.npz"
    try:
        np.savez_compressed(out_dir / "orientations.npz", **six_sensors(arrays))
        written["orientations"] = out_dir / "orientations.npz"
    except MvnxError as e:
        written["note"] = Path(str(e))
    np.savez_compressed(out_dir / "mvn_reference.npz", **reference_arrays(m))
    written["reference"] = out_dir / "mvn_reference.npz"
    return written
