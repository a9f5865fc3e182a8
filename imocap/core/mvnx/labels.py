"""MVN's labels and frames, and how they map to ours (docs/formats.md, "Xsens MVNX import").

World frame. MVN's global frame is x north (the heading reference), y west, z up (right-handed, "NWU");
ours is ENU. ``Q_ENU_FROM_MVN`` is +90° about z: ``v_enu = rotate(Q_ENU_FROM_MVN, v_mvn)``, so
``q_enu_from_x = Q_ENU_FROM_MVN ⊗ q_mvn_from_x`` for every MVN orientation (quaternions [w, x, y, z],
"q0 q1 q2 q3" in the file, global-from-local).

Sensors. The 17 MVN sensor locations carry our sensor names; six of them are our six sites (same
segment, nearly the same place): Pelvis → pelvis, Head → head, LeftForeArm/RightForeArm →
left_wrist/right_wrist, LeftLowerLeg/RightLowerLeg → left_lower_leg/right_lower_leg.
:data:`MVN_SITES` are :class:`~imocap.core.body.sites.SensorSite` for all 17 (the segment each rides on,
by the SMPL joint that rotates it), for a 17-sensor calibration and for the synthetic MVNX writer.

Joints. MVN's ``jointAngle`` is the ISB Z-X-Y decomposition in degrees, stored x, y, z. The joints whose
two segments and sequence are ours too (hips, knees, ankles, elbows, wrists) are compared
(:data:`COMPARABLE_JOINTS`); MVN's shoulder (upper arm relative to its shoulder segment), T4-shoulder,
spine and neck joints have other parents or sequences than ours and are not.
"""

from __future__ import annotations

import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.sites import DEFAULT_SITES, SensorSite

#: +90° about up: MVN's x (north) becomes our y (north), MVN's y (west) our −x.
Q_ENU_FROM_MVN = rot.from_rotvec(np.array([0.0, 0.0, np.pi / 2]))

#: m/s², the gravity MVN removes from ``sensorFreeAcceleration`` (added back for a specific force).
GRAVITY = 9.81

#: MVN's 23 segments, in MVN's order, with the SMPL joint that rotates the nearest of our segments.
SEGMENTS: tuple[tuple[str, str], ...] = (
    ("Pelvis", "pelvis"),
    ("L5", "spine1"),
    ("L3", "spine1"),
    ("T12", "spine2"),
    ("T8", "spine3"),
    ("Neck", "neck"),
    ("Head", "head"),
    ("RightShoulder", "right_collar"),
    ("RightUpperArm", "right_shoulder"),
    ("RightForeArm", "right_elbow"),
    ("RightHand", "right_wrist"),
    ("LeftShoulder", "left_collar"),
    ("LeftUpperArm", "left_shoulder"),
    ("LeftForeArm", "left_elbow"),
    ("LeftHand", "left_wrist"),
    ("RightUpperLeg", "right_hip"),
    ("RightLowerLeg", "right_knee"),
    ("RightFoot", "right_ankle"),
    ("RightToe", "right_foot"),
    ("LeftUpperLeg", "left_hip"),
    ("LeftLowerLeg", "left_knee"),
    ("LeftFoot", "left_ankle"),
    ("LeftToe", "left_foot"),
)
MVN_SEGMENTS: tuple[str, ...] = tuple(s for s, _ in SEGMENTS)
SMPL_OF_SEGMENT: dict[str, str] = dict(SEGMENTS)

#: MVN's 17 sensor locations (labelled by their segment) → our sensor name.
SENSORS: tuple[tuple[str, str], ...] = (
    ("Pelvis", "pelvis"),
    ("T8", "sternum"),
    ("Head", "head"),
    ("RightShoulder", "right_clavicle"),
    ("RightUpperArm", "right_upper_arm"),
    ("RightForeArm", "right_wrist"),
    ("RightHand", "right_hand"),
    ("LeftShoulder", "left_clavicle"),
    ("LeftUpperArm", "left_upper_arm"),
    ("LeftForeArm", "left_wrist"),
    ("LeftHand", "left_hand"),
    ("RightUpperLeg", "right_upper_leg"),
    ("RightLowerLeg", "right_lower_leg"),
    ("RightFoot", "right_foot"),
    ("LeftUpperLeg", "left_upper_leg"),
    ("LeftLowerLeg", "left_lower_leg"),
    ("LeftFoot", "left_foot"),
)
MVN_SENSORS: tuple[str, ...] = tuple(s for s, _ in SENSORS)
OUR_SENSOR: dict[str, str] = dict(SENSORS)

#: MVN's 22 joints, in MVN's order.
MVN_JOINTS: tuple[str, ...] = (
    "jL5S1", "jL4L3", "jL1T12", "jT9T8", "jT1C7", "jC1Head",
    "jRightT4Shoulder", "jRightShoulder", "jRightElbow", "jRightWrist",
    "jLeftT4Shoulder", "jLeftShoulder", "jLeftElbow", "jLeftWrist",
    "jRightHip", "jRightKnee", "jRightAnkle", "jRightBallFoot",
    "jLeftHip", "jLeftKnee", "jLeftAnkle", "jLeftBallFoot",
)  # fmt: skip

#: MVN joint → our joint (imocap.core.anatomy.joint_angles.JOINTS) with the same segments and ISB Z-X-Y.
COMPARABLE_JOINTS: dict[str, str] = {
    "jRightHip": "right_hip",
    "jRightKnee": "right_knee",
    "jRightAnkle": "right_ankle",
    "jRightElbow": "right_elbow",
    "jRightWrist": "right_wrist",
    "jLeftHip": "left_hip",
    "jLeftKnee": "left_knee",
    "jLeftAnkle": "left_ankle",
    "jLeftElbow": "left_elbow",
    "jLeftWrist": "left_wrist",
}

_SIX = {s.name: s for s in DEFAULT_SITES}

#: The 17 sensor sites (our names, MVN's order): our six sites as they are, the others placed alike.
MVN_SITES: tuple[SensorSite, ...] = (
    _SIX["pelvis"],
    SensorSite("sternum", "spine3", "neck", 0.5, (0.0, 0.0, 0.10)),
    _SIX["head"],
    SensorSite("right_clavicle", "right_collar", "right_shoulder", 0.5, (0.0, 0.05, 0.0)),
    SensorSite("right_upper_arm", "right_shoulder", "right_elbow", 0.5, (0.0, 0.04, 0.0)),
    _SIX["right_wrist"],
    SensorSite("right_hand", "right_wrist", "right_hand", 0.5, (0.0, 0.02, 0.0)),
    SensorSite("left_clavicle", "left_collar", "left_shoulder", 0.5, (0.0, 0.05, 0.0)),
    SensorSite("left_upper_arm", "left_shoulder", "left_elbow", 0.5, (0.0, 0.04, 0.0)),
    _SIX["left_wrist"],
    SensorSite("left_hand", "left_wrist", "left_hand", 0.5, (0.0, 0.02, 0.0)),
    SensorSite("right_upper_leg", "right_hip", "right_knee", 0.5, (0.0, 0.0, 0.06)),
    _SIX["right_lower_leg"],
    SensorSite("right_foot", "right_ankle", "right_foot", 0.5, (0.0, 0.04, 0.0)),
    SensorSite("left_upper_leg", "left_hip", "left_knee", 0.5, (0.0, 0.0, 0.06)),
    _SIX["left_lower_leg"],
    SensorSite("left_foot", "left_ankle", "left_foot", 0.5, (0.0, 0.04, 0.0)),
)
