"""The SMPL 24-joint kinematic tree: names, order, parents, and the joints the pose model predicts.

Joint rotations are parent-relative; joint 0 (pelvis) is the root. Names and order are
SMPL's. The pose model predicts the 15 major joints of thesis §7.5.3; the other 9 are identity.
"""

from __future__ import annotations

JOINT_NAMES: tuple[str, ...] = (
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_hand",
    "right_hand",
)

#: Parent index of each joint (-1 for the root), SMPL order.
PARENTS: tuple[int, ...] = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21)

N_JOINTS = len(JOINT_NAMES)

JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINT_NAMES)}

#: The 15 major joints the pose model predicts (thesis §7.5.3: hips, spine0–2, knees, neck,
#: clavicles, head, shoulders, elbows), as SMPL joint indices in SMPL order.
MAJOR_JOINTS: tuple[int, ...] = tuple(
    JOINT_INDEX[n]
    for n in (
        "left_hip",
        "right_hip",
        "spine1",
        "left_knee",
        "right_knee",
        "spine2",
        "spine3",
        "neck",
        "left_collar",
        "right_collar",
        "head",
        "left_shoulder",
        "right_shoulder",
        "left_elbow",
        "right_elbow",
    )
)


def mirror_index(i: int) -> int:
    """Index of the joint that mirrors joint ``i`` across the body's sagittal plane."""
    name = JOINT_NAMES[i]
    if name.startswith("left_"):
        return JOINT_INDEX["right_" + name[5:]]
    if name.startswith("right_"):
        return JOINT_INDEX["left_" + name[6:]]
    return i


MIRROR: tuple[int, ...] = tuple(mirror_index(i) for i in range(N_JOINTS))
