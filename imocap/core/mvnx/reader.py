"""Read an MVNX file (versions 3 and 4): what MVN stored, in MVN's frames and units.

An MVNX file is XML (namespace ``http://www.xsens.com/mvn/mvnx``, also read without one)::

    <mvnx version="4"> <mvn .../> <comment/>
      <subject label=... frameRate="60" segmentCount="23">
        <segments><segment label="Pelvis" id="1">...</segment>...</segments>
        <sensors><sensor label="Pelvis"/>...</sensors>
        <joints><joint label="jL5S1">...</joint>...</joints>
        <frames>
          <frame type="identity"|"tpose"|"tpose-isb"|"calibration" .../>   (skipped)
          <frame time="0" index="0" type="normal">                          (one per sample)
            <orientation> 4 × segments </orientation>        segment, global-from-segment, q0 q1 q2 q3
            <sensorOrientation> 4 × sensors </sensorOrientation>          global-from-sensor
            <sensorFreeAcceleration> 3 × sensors </...>       m/s², global frame, gravity removed
            <sensorAngularVelocity> 3 × sensors </...>        rad/s (when exported; kept as stored)
            <jointAngle> 3 × joints </jointAngle>             deg, ISB Z-X-Y, stored x y z
          </frame> ...

``time`` is ms from the start of the recording (used for t_ns); version 4 also has ``ms``, the wall
clock. Frames are read one at a time (iterparse), so long recordings fit in memory as arrays only.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np


class MvnxError(ValueError):
    """An MVNX file that cannot be read as such; the message says what is wrong and what to do."""


@dataclass
class MvnxData:
    """One MVNX recording as stored (MVN's global frame: x north, y west, z up).

    version: the file's MVNX version ("3", "4"); frame_rate: Hz; t_ns: [T] int64 from the first frame;
    segments [K], sensors [S], joints [J]: MVN labels; q_mvn_from_segment [T, K, 4];
    q_mvn_from_sensor [T, S, 4]; sensor_free_acc [T, S, 3] m/s² (global, no gravity);
    sensor_angular_velocity [T, S, 3] rad/s or None; joint_angle_deg [T, J, 3] (Z-X-Y, as x y z) or None.
    """

    version: str
    frame_rate: float
    t_ns: np.ndarray
    segments: tuple[str, ...]
    sensors: tuple[str, ...]
    joints: tuple[str, ...]
    q_mvn_from_segment: np.ndarray
    q_mvn_from_sensor: np.ndarray
    sensor_free_acc: np.ndarray
    sensor_angular_velocity: np.ndarray | None
    joint_angle_deg: np.ndarray | None


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _labels(parent: ET.Element | None, child: str) -> tuple[str, ...]:
    if parent is None:
        return ()
    return tuple(e.get("label", "") for e in parent if _local(e.tag) == child)


def read_mvnx(path: str | Path) -> MvnxData:
    """Read ``path``; raises :class:`MvnxError` for a file that is not MVNX 3/4 or lacks sensor data."""
    path = Path(path)
    version = None
    frame_rate = None
    segments = sensors = joints = ()
    cols: dict[str, list[np.ndarray]] = {
        k: []
        for k in ("orientation", "sensorOrientation", "sensorFreeAcceleration", "sensorAngularVelocity", "jointAngle")
    }
    times: list[float] = []
    try:
        for event, el in ET.iterparse(path, events=("start", "end")):
            tag = _local(el.tag)
            if event == "start":
                if tag == "mvnx":
                    version = el.get("version")
                elif tag == "subject":
                    frame_rate = el.get("frameRate")
                continue
            if tag == "segments":
                segments = _labels(el, "segment")
            elif tag == "sensors":
                sensors = _labels(el, "sensor")
            elif tag == "joints":
                joints = _labels(el, "joint")
            elif tag == "frame":
                if el.get("type", "normal") == "normal":
                    times.append(float(el.get("time", "nan")))
                    got = {_local(c.tag): c.text or "" for c in el}
                    for k, v in cols.items():
                        v.append(np.array(got[k].split(), dtype=float) if k in got else None)
                el.clear()
    except ET.ParseError as e:
        raise MvnxError(f"mvnx: {path} is not well-formed XML ({e}); export it again from MVN") from None
    except OSError as e:
        raise MvnxError(f"mvnx: cannot read {path} ({e})") from None
    if version is None:
        raise MvnxError(f"mvnx: {path} has no <mvnx> root element: is it an MVNX export?")
    if version.split(".")[0] not in ("3", "4"):
        raise MvnxError(f"mvnx: {path} is MVNX version {version}; versions 3 and 4 are read")
    if not times:
        raise MvnxError(f"mvnx: {path} has no frames of type 'normal' (no recorded data)")
    if not sensors:
        raise MvnxError(f"mvnx: {path} lists no <sensors>: export it with sensor data from MVN")
    T, S, K, J = len(times), len(sensors), len(segments), len(joints)

    def stack(key: str, width: int, required: bool) -> np.ndarray | None:
        rows = cols[key]
        if all(r is None for r in rows):
            if required:
                raise MvnxError(f"mvnx: {path} has no <{key}> in its frames: export it with sensor data from MVN")
            return None
        for i, r in enumerate(rows):
            if r is None or r.size != width:
                raise MvnxError(
                    f"mvnx: {path}: frame {i} has {0 if r is None else r.size} values in <{key}>, "
                    f"expected {width}; the file is damaged or cut short"
                )
        return np.stack(rows)

    t = np.asarray(times)
    if not np.all(np.isfinite(t)):
        raise MvnxError(f"mvnx: {path}: a frame has no 'time' attribute (ms)")
    q_seg = stack("orientation", 4 * K, True) if K else None
    return MvnxData(
        version=version,
        frame_rate=float(frame_rate) if frame_rate else float(1000.0 / np.median(np.diff(t))) if T > 1 else 0.0,
        t_ns=np.round((t - t[0]) * 1e6).astype(np.int64),
        segments=segments,
        sensors=sensors,
        joints=joints,
        q_mvn_from_segment=np.zeros((T, 0, 4)) if q_seg is None else q_seg.reshape(T, K, 4),
        q_mvn_from_sensor=stack("sensorOrientation", 4 * S, True).reshape(T, S, 4),
        sensor_free_acc=stack("sensorFreeAcceleration", 3 * S, True).reshape(T, S, 3),
        sensor_angular_velocity=None
        if (w := stack("sensorAngularVelocity", 3 * S, False)) is None
        else w.reshape(T, S, 3),
        joint_angle_deg=None if (a := stack("jointAngle", 3 * J, False)) is None or J == 0 else a.reshape(T, J, 3),
    )
