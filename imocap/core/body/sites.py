"""The six sensor sites and how a sensor is mounted on its body segment.

A segment is named by the SMPL joint that rotates it (the left forearm is moved by
``left_elbow``). A site puts the sensor a fraction of the way along the segment towards its
child joint, pushed out from the bone axis by a surface offset, with a sensor-to-segment
rotation ``q_segment_from_sensor``. Tests mount sensors imperfectly by changing these.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_INDEX


@dataclass(frozen=True)
class SensorSite:
    """Where one sensor sits.

    name: sensor name (also the key chunk on the bus); segment: SMPL joint whose rotation moves the
    segment; toward: child joint the fraction is measured towards (None: at the joint itself);
    fraction: 0–1 along segment → toward; surface_m: [3] m extra offset in the segment frame (skin,
    strap); q_segment_from_sensor: [4] mounting rotation.
    """

    name: str
    segment: str
    toward: str | None
    fraction: float = 0.0
    surface_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    q_segment_from_sensor: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

    @property
    def segment_index(self) -> int:
        return JOINT_INDEX[self.segment]

    def position_in_segment(self, offsets: np.ndarray) -> np.ndarray:
        """[3] m, sensor position in the segment frame, given rest offsets [24, 3] m."""
        along = np.zeros(3) if self.toward is None else self.fraction * np.asarray(offsets)[JOINT_INDEX[self.toward]]
        return along + np.asarray(self.surface_m)

    def mounted(self, q_segment_from_sensor=None, surface_m=None, fraction=None) -> SensorSite:
        """A copy with a different mounting (for imperfect placement in tests and augmentation)."""
        return replace(
            self,
            q_segment_from_sensor=tuple(
                self.q_segment_from_sensor if q_segment_from_sensor is None else q_segment_from_sensor
            ),
            surface_m=tuple(self.surface_m if surface_m is None else surface_m),
            fraction=self.fraction if fraction is None else fraction,
        )


#: The six sites of thesis §7.4: wrists on the distal forearm, lower legs, head, pelvis (root).
DEFAULT_SITES: tuple[SensorSite, ...] = (
    SensorSite("left_wrist", "left_elbow", "left_wrist", 0.85, (0.0, 0.03, 0.0)),
    SensorSite("right_wrist", "right_elbow", "right_wrist", 0.85, (0.0, 0.03, 0.0)),
    SensorSite("left_lower_leg", "left_knee", "left_ankle", 0.45, (0.0, 0.0, 0.05)),
    SensorSite("right_lower_leg", "right_knee", "right_ankle", 0.45, (0.0, 0.0, 0.05)),
    SensorSite("head", "head", None, 0.0, (0.0, 0.10, 0.0)),
    SensorSite("pelvis", "pelvis", None, 0.0, (0.0, 0.0, -0.10)),
)

SENSOR_NAMES: tuple[str, ...] = tuple(s.name for s in DEFAULT_SITES)

#: Nine lower-body sites (a gait set-up of nine body-worn sensors): pelvis (back), thighs (front,
#: mid-segment), shanks (front, 45 % down), ankles (outside of the shank just above the ankle, 90 %
#: down) and feet (on the instep, half-way to the toes). Feet and ankles sit 5–15 cm above the floor.
LOWER_BODY_SITES: tuple[SensorSite, ...] = (
    SensorSite("pelvis", "pelvis", None, 0.0, (0.0, 0.0, -0.10)),
    SensorSite("left_thigh", "left_hip", "left_knee", 0.5, (0.0, 0.0, 0.07)),
    SensorSite("right_thigh", "right_hip", "right_knee", 0.5, (0.0, 0.0, 0.07)),
    SensorSite("left_lower_leg", "left_knee", "left_ankle", 0.45, (0.0, 0.0, 0.05)),
    SensorSite("right_lower_leg", "right_knee", "right_ankle", 0.45, (0.0, 0.0, 0.05)),
    SensorSite("left_ankle", "left_knee", "left_ankle", 0.9, (0.05, 0.0, 0.0)),
    SensorSite("right_ankle", "right_knee", "right_ankle", 0.9, (-0.05, 0.0, 0.0)),
    SensorSite("left_foot", "left_ankle", "left_foot", 0.5, (0.0, 0.04, 0.0)),
    SensorSite("right_foot", "right_ankle", "right_foot", 0.5, (0.0, 0.04, 0.0)),
)


def site_by_name(name: str, sites: tuple[SensorSite, ...] = DEFAULT_SITES) -> SensorSite:
    """The site called ``name``; ValueError listing the known names otherwise."""
    for s in sites:
        if s.name == name:
            return s
    raise ValueError(f"unknown sensor site '{name}' (known: {', '.join(x.name for x in sites)})")


def sensor_poses(
    q_world_from_joint: np.ndarray, pos_world: np.ndarray, offsets: np.ndarray, sites=DEFAULT_SITES
) -> tuple[np.ndarray, np.ndarray]:
    """Sensor orientations and positions from forward kinematics.

    q_world_from_joint: [..., 24, 4]; pos_world: [..., 24, 3] m; offsets: [24, 3] m.
    Returns (q_world_from_sensor [..., S, 4], pos_world_sensor [..., S, 3] m), in the same world
    frame as the inputs.
    """
    idx = [s.segment_index for s in sites]
    q_seg = q_world_from_joint[..., idx, :]
    local = np.stack([s.position_in_segment(offsets) for s in sites])  # [S, 3]
    pos = pos_world[..., idx, :] + rot.rotate(q_seg, local)
    q_mount = np.array([s.q_segment_from_sensor for s in sites], dtype=float)
    return rot.mul(q_seg, q_mount), pos
