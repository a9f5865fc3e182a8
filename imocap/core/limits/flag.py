"""The pose message's per-joint ``implausible`` bits: predicted joints outside their learned range.

A predicted joint (one of :data:`imocap.core.body.joints.MAJOR_JOINTS`) is implausible when the
shipped maps (:mod:`imocap.core.limits.maps`) judge its rotation invalid at a tolerance of
:data:`FLAG_TOLERANCE_DEG`. The pose service sets PoseFrame.implausible_joints to these bits and
PoseFlag.LIMIT_VIOLATION where any is set. The other joints are identity in the model's output and
are not checked.
"""

from __future__ import annotations

from functools import cache

import numpy as np

from imocap.core.body.joints import MAJOR_JOINTS
from imocap.core.limits.maps import DEFAULT_TOLERANCE_DEG, LimitMaps

#: Tolerance (°, swing and twist) of the live flag: the maps' default (docs/limits.md).
FLAG_TOLERANCE_DEG = DEFAULT_TOLERANCE_DEG

#: PoseFlag.LIMIT_VIOLATION (proto/imocap/pose.proto), repeated here so core code needs no pose import.
LIMIT_VIOLATION = 4


@cache
def shipped_maps() -> LimitMaps:
    """The maps shipped in the repository, loaded once per process (and widened once for the flag)."""
    maps = LimitMaps.load()
    maps.widened(FLAG_TOLERANCE_DEG)
    return maps


def implausible_joints(joint_rotvec: np.ndarray, maps: LimitMaps | None = None) -> np.ndarray:
    """uint32 [n]: bit j set where predicted joint j of poses ``joint_rotvec`` [n, 24, 3] rad is out of range."""
    maps = maps or shipped_maps()
    joints = tuple(j for j in maps.joints if j in MAJOR_JOINTS)
    invalid = ~maps.valid_poses(joint_rotvec, FLAG_TOLERANCE_DEG, joints)
    weights = np.array([1 << j for j in joints], dtype=np.uint32)
    return (invalid.astype(np.uint32) * weights).sum(axis=1, dtype=np.uint32)


def limit_flags(bits: np.ndarray) -> np.ndarray:
    """uint32 [n]: LIMIT_VIOLATION where any bit of ``bits`` [n] is set, else 0 (to OR into PoseFrame.flags)."""
    return np.where(np.asarray(bits) != 0, np.uint32(LIMIT_VIOLATION), np.uint32(0))
