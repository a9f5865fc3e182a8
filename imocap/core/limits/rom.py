"""Range of motion of a session per joint, in the (s1, s2, τ) components, named per joint group.

The components are signed angles about the axes of the SMPL frame of the joint's parent (x left,
y up, z forward in the rest pose). Names give the anatomical movement each component mostly is;
the sign convention is stated once per group (``COMPONENT_NAMES``), e.g. for the knee +s1 (about +x)
is flexion. A joint's swing is (s1, s2) = the exponential map of its swing (docs/limits.md).
"""

from __future__ import annotations

import numpy as np

from imocap.core.body.joints import JOINT_NAMES
from imocap.core.limits.axes import TWIST_AXIS, swing_twist_of_poses
from imocap.core.limits.maps import DEFAULT_TOLERANCE_DEG, LimitMaps

#: (s1, s2, τ) names per twist axis (see the module docstring for the axes and signs).
COMPONENT_NAMES: dict[str, tuple[str, str, str]] = {
    # legs, spine, neck, head: about x (+ swings the segment backward for the legs, forward for the trunk),
    # about z (+ moves the segment to the body's left), twist about the segment
    "y": ("flexion_extension", "abduction_adduction", "axial_rotation"),
    # collars, arms, hands: about y (+ swings a left arm backward, a right arm forward),
    # about z (+ raises a left arm, lowers a right arm), twist about the segment
    "x": ("horizontal_flexion_extension", "elevation_depression", "axial_rotation"),
    # ankles, feet: about x (+ tips the toes down for a flat foot: plantar flexion), about y, twist about the foot
    "z": ("dorsi_plantar_flexion", "toe_in_out", "inversion_eversion"),
}


def range_of_motion(
    joint_rotvec: np.ndarray, maps: LimitMaps, joints: tuple[int, ...], tolerance_deg: float = DEFAULT_TOLERANCE_DEG
) -> dict:
    """Per joint of ``joints``: [min, max] degrees of each named component over the frames of
    ``joint_rotvec`` [T, 24, 3] rad, and the fraction of frames outside the learned normal range."""
    if len(joint_rotvec) == 0:
        raise ValueError("no frames for a range-of-motion report")
    params = np.degrees(swing_twist_of_poses(joint_rotvec, joints))
    valid = maps.valid_poses(joint_rotvec, tolerance_deg, joints)
    out = {}
    for m, j in enumerate(joints):
        names = COMPONENT_NAMES[TWIST_AXIS[j]]
        p = params[:, j]
        entry = {n: [float(p[:, c].min()), float(p[:, c].max())] for c, n in enumerate(names)}
        entry["fraction_outside_normal_range"] = float(1.0 - valid[:, m].mean())
        out[JOINT_NAMES[j]] = entry
    return out
