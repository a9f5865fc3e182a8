"""A small synthetic MVNX file from our simulator's truth, so the importer is tested without real files.

17 noiseless sensors on the sites of imocap.core.mvnx.labels.MVN_SITES (I-pose, then walking), written
as MVN would: orientations and free accelerations in MVN's global frame (x north, y west, z up),
segment orientations (MVN segments without a sensor of theirs — L5, L3, T12, Neck, toes — take the
orientation of the nearest segment that has one: a synthetic simplification), and ``jointAngle`` from
our own ISB angles on the true segments for the comparable joints (zero for the others).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np

from imocap.core import rotations as rot
from imocap.core.anatomy.joint_angles import joint_angles
from imocap.core.motion import session
from imocap.core.mvnx.labels import (
    COMPARABLE_JOINTS,
    GRAVITY,
    MVN_JOINTS,
    MVN_SEGMENTS,
    MVN_SENSORS,
    MVN_SITES,
    OUR_SENSOR,
    Q_ENU_FROM_MVN,
)
from imocap.core.sim.pipeline import synthesize_recording

RATE = 60.0
#: MVN segment without a sensor → the MVN sensor whose segment stands in for it (synthetic only)
_STAND_IN = {
    "L5": "Pelvis",
    "L3": "Pelvis",
    "T12": "T8",
    "Neck": "Head",
    "RightToe": "RightFoot",
    "LeftToe": "LeftFoot",
}


@lru_cache(maxsize=2)
def truth(seconds: float = 8.0, seed: int = 1):
    """(t_ns [T], q_enu_from_sensor [T, 17, 4], acc [T, 17, 3] sensor frame, q_enu_from_segment [T, 17, 4])."""
    m = session([("i_pose", 2.5), ("walk", seconds - 2.5)], rate_hz=RATE, seed=seed)
    rec = synthesize_recording(m, None, RATE, seed=seed, errors=False, joint_truth=False, sites=MVN_SITES)
    return rec.t_ns, rec.q_world_from_sensor, rec.acc, rec.extras["truth_q_world_from_segment"]


def _fmt(a: np.ndarray) -> str:
    return " ".join(f"{v:.9g}" for v in np.ravel(a))


def write_mvnx(path: str | Path, version: str = "4", seconds: float = 8.0, with_joint_angles: bool = True) -> Path:
    """Write the synthetic recording as an MVNX file of ``version`` ("3" or "4"); returns the path."""
    t_ns, q_enu, acc, q_seg_enu = truth(seconds)
    T = len(t_ns)
    q_mvn = rot.mul(rot.conj(Q_ENU_FROM_MVN), q_enu)
    free = rot.rotate(q_mvn, acc) - np.array([0.0, 0.0, GRAVITY])
    seg_mvn = rot.mul(rot.conj(Q_ENU_FROM_MVN), q_seg_enu)
    sensor_of = {s: i for i, s in enumerate(MVN_SENSORS)}
    seg_idx = [sensor_of[_STAND_IN.get(s, s)] for s in MVN_SEGMENTS]
    smpl = [site.segment for site in MVN_SITES]
    ja = np.zeros((T, len(MVN_JOINTS), 3))
    if with_joint_angles:
        block = joint_angles(q_seg_enu, smpl, None, "ISB")
        for mj, oj in COMPARABLE_JOINTS.items():
            zxy = np.rad2deg(block.angles[:, block.joints.index(oj)])
            ja[:, MVN_JOINTS.index(mj)] = np.stack([zxy[:, 1], zxy[:, 2], zxy[:, 0]], axis=-1)  # stored x y z
    ns = "" if version == "3" else ' xmlns="http://www.xsens.com/mvn/mvnx"'
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<mvnx version="{version}"{ns}>',
        '<mvn version="synthetic" build="imocap tests"/>',
        "<comment>synthetic, from the imocap simulator</comment>",
        f'<subject label="synthetic" frameRate="{RATE:g}" segmentCount="{len(MVN_SEGMENTS)}">',
        "<segments>",
        *(f'<segment label="{s}" id="{i + 1}"/>' for i, s in enumerate(MVN_SEGMENTS)),
        "</segments>",
        "<sensors>",
        *(f'<sensor label="{s}"/>' for s in MVN_SENSORS),
        "</sensors>",
        "<joints>",
        *(f'<joint label="{j}"/>' for j in MVN_JOINTS),
        "</joints>",
        f'<frames segmentCount="{len(MVN_SEGMENTS)}" sensorCount="{len(MVN_SENSORS)}" jointCount="{len(MVN_JOINTS)}">',
        f'<frame time="0" index="-1" type="tpose"><orientation>{_fmt(np.tile(rot.IDENTITY, 23))}</orientation></frame>',
    ]
    for k in range(T):
        ms = int(round((t_ns[k] - t_ns[0]) * 1e-6))
        parts = [
            f'<frame time="{ms}" index="{k}" type="normal">',
            f"<orientation>{_fmt(seg_mvn[k, seg_idx])}</orientation>",
            f"<sensorFreeAcceleration>{_fmt(free[k])}</sensorFreeAcceleration>",
            f"<sensorOrientation>{_fmt(q_mvn[k])}</sensorOrientation>",
        ]
        if with_joint_angles:
            parts.append(f"<jointAngle>{_fmt(ja[k])}</jointAngle>")
        parts.append("</frame>")
        lines.append("".join(parts))
    lines += ["</frames>", "</subject>", "</mvnx>"]
    path = Path(path)
    path.write_text("\n".join(lines))
    return path


__all__ = ["OUR_SENSOR", "truth", "write_mvnx"]
