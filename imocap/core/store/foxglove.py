"""The skeleton as a ``foxglove.FrameTransforms`` message (JSON), so Foxglove's 3D panel shows the body moving.

One transform per SMPL joint: ``<site>/<person>/smpl`` under ``world`` (ENU, z up) turns the SMPL
frame (y up) into ENU; the pelvis sits under it at the root position with the root rotation; every
other joint sits under its parent at its rest offset with its parent-relative rotation. The 3D panel
draws each frame's axes and a line to its parent: the skeleton. σ stays in our own PoseFrame messages.
Schema: Foxglove's FrameTransforms, JSON encoding (https://docs.foxglove.dev/docs/visualization/message-schemas/frame-transforms).
"""

from __future__ import annotations

import json

import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_NAMES, PARENTS
from imocap.core.body.motion import Q_ENU_FROM_SMPL, R_ENU_FROM_SMPL
from imocap.core.body.skeleton import pelvis_height, rest_offsets

SCHEMA_NAME = "foxglove.FrameTransforms"
WORLD = "world"

_VEC = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
_QUAT = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}
_TIME = {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}
#: JSON schema of foxglove.FrameTransforms (the fields we fill).
JSON_SCHEMA = {
    "title": SCHEMA_NAME,
    "type": "object",
    "properties": {
        "transforms": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {
                    "timestamp": _TIME,
                    "parent_frame_id": {"type": "string"},
                    "child_frame_id": {"type": "string"},
                    "translation": _VEC,
                    "rotation": _QUAT,
                },
            },
        }
    },
}
SCHEMA_DATA = json.dumps(JSON_SCHEMA).encode()

_OFFSETS = rest_offsets()


def topic(subject: str) -> str:
    """The recording channel of a subject's skeleton (not a bus key)."""
    return f"foxglove/{subject}/skeleton"


class SkeletonEncoder:
    """FrameTransforms JSON of one subject's poses: the whole message is one format string made once
    (frame names, rest offsets), filled per pose with the stamp, the root position and 24 quaternions."""

    def __init__(self, subject: str) -> None:
        base = f"{subject}/smpl"
        x, y, z, w = _xyzw(Q_ENU_FROM_SMPL)
        stamp = '"timestamp":{"sec":%d,"nsec":%d},'
        rot_slots = '"rotation":{"x":%.6f,"y":%.6f,"z":%.6f,"w":%.6f}}'
        parts = [
            "{" + stamp + _names(WORLD, base) + '"translation":{"x":0,"y":0,"z":0},'
            f'"rotation":{{"x":{x:.6f},"y":{y:.6f},"z":{z:.6f},"w":{w:.6f}}}}}'
        ]
        for j, name in enumerate(JOINT_NAMES):
            parent = base if PARENTS[j] < 0 else f"{subject}/{JOINT_NAMES[PARENTS[j]]}"
            if PARENTS[j] < 0:
                trans = '"translation":{"x":%.5f,"y":%.5f,"z":%.5f},'
            else:
                o = _OFFSETS[j]
                trans = f'"translation":{{"x":{o[0]:.5f},"y":{o[1]:.5f},"z":{o[2]:.5f}}},'
            parts.append("{" + stamp + _names(parent, f"{subject}/{name}") + trans + rot_slots)
        self._format = '{"transforms":[' + ",".join(parts) + "]}"

    def encode(self, t_ns: int, joint_rotvec: np.ndarray, root_position_enu: np.ndarray | None = None) -> bytes:
        """JSON FrameTransforms of one pose: joint_rotvec [24, 3] rad (SMPL, parent-relative), root [3] m ENU."""
        q = rot.from_rotvec(np.asarray(joint_rotvec, float).reshape(24, 3))  # [24, 4] w, x, y, z
        if root_position_enu is None or len(root_position_enu) != 3:
            root = [0.0, pelvis_height(), 0.0]
        else:
            root = (R_ENU_FROM_SMPL.T @ np.asarray(root_position_enu, float)).tolist()
        sec, nsec = divmod(int(t_ns), 1_000_000_000)
        xyzw = q[:, [1, 2, 3, 0]].tolist()
        values: list = [sec, nsec, sec, nsec, *root, *xyzw[0]]
        for j in range(1, len(JOINT_NAMES)):
            values += [sec, nsec, *xyzw[j]]
        return (self._format % tuple(values)).encode()


def _names(parent: str, child: str) -> str:
    return '"parent_frame_id":"' + parent + '","child_frame_id":"' + child + '",'


def frame_transforms(
    subject: str, t_ns: int, joint_rotvec: np.ndarray, root_position_enu: np.ndarray | None = None
) -> bytes:
    """One pose's FrameTransforms JSON (see :class:`SkeletonEncoder`, which is faster for a stream)."""
    return SkeletonEncoder(subject).encode(t_ns, joint_rotvec, root_position_enu)


def _xyzw(q: np.ndarray) -> tuple[float, float, float, float]:
    return float(q[1]), float(q[2]), float(q[3]), float(q[0])
