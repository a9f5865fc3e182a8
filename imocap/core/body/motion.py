"""A motion: joint rotations and root trajectory of the SMPL-style body over time.

Frames: the motion lives in the SMPL world frame (x to the body's left at rest, y up,
z forward), as SMPL and the mocap readers do. ``R_ENU_FROM_SMPL`` turns it into the ENU world of
the sensors: a subject at rest faces north (SMPL z → ENU y), up is up (SMPL y → ENU z), and the
body's left is west (SMPL x → ENU −x).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.joints import N_JOINTS

#: Rotation matrix R_enu_from_smpl: v_enu = R @ v_smpl.
R_ENU_FROM_SMPL = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
#: The same rotation as a quaternion q_enu_from_smpl [4].
Q_ENU_FROM_SMPL = rot.from_matrix(R_ENU_FROM_SMPL)


@dataclass
class Motion:
    """T frames of an SMPL-style body.

    name: identifier (source file or procedural generator); rate_hz: frame rate (Hz);
    joint_rotvec: [T, 24, 3] rad, parent-relative exponential maps in SMPL order (joint 0 is the
    root's rotation in the SMPL world frame); root_pos: [T, 3] m, pelvis position in the SMPL
    world frame; offsets: [24, 3] m, each joint's rest-pose offset from its parent in the SMPL
    frame (offsets[0] is unused and zero); source/licence: provenance of real data.
    """

    name: str
    rate_hz: float
    joint_rotvec: np.ndarray
    root_pos: np.ndarray
    offsets: np.ndarray
    source: str = "procedural"
    licence: str = "Apache-2.0 (generated)"
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.joint_rotvec = np.asarray(self.joint_rotvec, dtype=float)
        self.root_pos = np.asarray(self.root_pos, dtype=float)
        self.offsets = np.asarray(self.offsets, dtype=float)
        T = self.joint_rotvec.shape[0]
        if self.joint_rotvec.shape != (T, N_JOINTS, 3):
            raise ValueError(
                f"motion '{self.name}': joint_rotvec has shape {self.joint_rotvec.shape}, expected [T, 24, 3]"
            )
        if self.root_pos.shape != (T, 3):
            raise ValueError(f"motion '{self.name}': root_pos has shape {self.root_pos.shape}, expected [{T}, 3]")
        if self.offsets.shape != (N_JOINTS, 3):
            raise ValueError(f"motion '{self.name}': offsets has shape {self.offsets.shape}, expected [24, 3]")
        if self.rate_hz <= 0:
            raise ValueError(f"motion '{self.name}': rate_hz must be positive, got {self.rate_hz}")

    @property
    def n_frames(self) -> int:
        return int(self.joint_rotvec.shape[0])

    @property
    def duration_s(self) -> float:
        return self.n_frames / self.rate_hz

    @property
    def times_s(self) -> np.ndarray:
        """[T] s, time of each frame from 0."""
        return np.arange(self.n_frames) / self.rate_hz

    def joint_quats(self) -> np.ndarray:
        """[T, 24, 4] parent-relative joint rotations as unit quaternions q_parent_from_joint."""
        return rot.from_rotvec(self.joint_rotvec)

    def slice(self, start: int, stop: int) -> Motion:
        """Frames [start, stop) as a new Motion."""
        return Motion(
            self.name,
            self.rate_hz,
            self.joint_rotvec[start:stop],
            self.root_pos[start:stop],
            self.offsets,
            self.source,
            self.licence,
            dict(self.meta),
        )
