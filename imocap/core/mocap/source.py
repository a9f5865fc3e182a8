"""A source file's skeleton and motion, before mapping onto the SMPL-style body.

Both readers (ASF/AMC and BVH) produce the same two objects, so the mapping onto our body
(:mod:`imocap.core.mocap.mapping`) is one piece of code for every format.

Model: a source **joint** sits at the start of the segment it rotates (a BVH joint; for ASF, the
start of a bone, with ``root`` as joint 0). Its rest offset from its parent joint is given in the
source's world axes and units. A joint's motion is its global rotation *relative to the rest
pose*, ``q_world_from_joint`` with joint frames aligned to the world in the rest pose (the ASF
"zero pose", the BVH pose with all channels 0). A joint's children are carried by it:
``pos_child = pos_joint + rotate(q_world_from_joint, offset_child)``. A joint without children may
have an end site (``"<joint>.end"``): the far end of its segment (BVH ``End Site``, the end of a
leaf ASF bone).

A *point* is a joint name or ``"<joint>.end"``; mapping files refer to points.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from imocap.core import rotations as rot


@dataclass
class SourceSkeleton:
    """Rest skeleton of a source file.

    names: [J] joint names (joint 0 is the root); parents: [J] parent index (−1 for the root),
    parents precede children; offsets: [J, 3] source units, rest offset of each joint from its
    parent in the source's world axes (offsets[0]: root offset, usually 0); end_sites: joint
    index → [3] offset of that joint's end site; units_to_m: metres per source unit where the file
    declares it (ASF), else None; kind: ``"asf"`` or ``"bvh"``.
    """

    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray
    end_sites: dict[int, np.ndarray] = field(default_factory=dict)
    units_to_m: float | None = None
    kind: str = "bvh"

    def __post_init__(self) -> None:
        self.names = tuple(self.names)
        self.parents = tuple(int(p) for p in self.parents)
        self.offsets = np.asarray(self.offsets, dtype=float).reshape(len(self.names), 3)
        if len(set(self.names)) != len(self.names):
            dup = sorted({n for n in self.names if self.names.count(n) > 1})
            raise ValueError(f"skeleton has duplicate joint names {dup}; rename them in the file")
        for j, p in enumerate(self.parents):
            if (j == 0) != (p == -1) or p >= j:
                raise ValueError(f"skeleton joint {self.names[j]!r}: parent index {p} must precede it (root first)")
        self._index = {n: i for i, n in enumerate(self.names)}

    @property
    def n_joints(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Index of joint ``name``; a clear error lists the joints when it is missing."""
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(
                f"joint {name!r} is not in this {self.kind} skeleton (joints: {', '.join(self.names)})"
            ) from None

    def has_point(self, point: str) -> bool:
        """Whether ``point`` (a joint name or ``"<joint>.end"``) exists in this skeleton."""
        if point.endswith(".end"):
            j = self._index.get(point[:-4])
            return j is not None and j in self.end_sites
        return point in self._index

    def _resolve(self, point: str) -> tuple[int, np.ndarray]:
        """(joint index carrying the point, offset of the point from that joint in rest)."""
        if point.endswith(".end"):
            j = self.index(point[:-4])
            if j not in self.end_sites:
                raise KeyError(f"joint {point[:-4]!r} has no end site in this {self.kind} skeleton")
            return j, self.end_sites[j]
        if point in self._index:
            j = self._index[point]
            return j, np.zeros(3)
        raise KeyError(f"point {point!r} is not in this {self.kind} skeleton (joints: {', '.join(self.names)})")

    def rest_positions(self) -> np.ndarray:
        """[J, 3] source units: joint positions in the rest pose, root at its offset."""
        pos = np.zeros((self.n_joints, 3))
        for j, p in enumerate(self.parents):
            pos[j] = self.offsets[j] if p < 0 else pos[p] + self.offsets[j]
        return pos

    def rest_point(self, point: str) -> np.ndarray:
        """[3] source units: rest position of a point (joint or ``"<joint>.end"``)."""
        j, off = self._resolve(point)
        return self.rest_positions()[j] + off


@dataclass
class SourceMotion:
    """T frames of a source skeleton.

    skeleton: the rest skeleton; rate_hz: frame rate (Hz); q_world_from_joint: [T, J, 4] global
    rotation of each joint relative to the rest pose (identity = rest); root_pos: [T, 3] source
    units, world position of joint 0.
    """

    skeleton: SourceSkeleton
    rate_hz: float
    q_world_from_joint: np.ndarray
    root_pos: np.ndarray

    @property
    def n_frames(self) -> int:
        return int(self.q_world_from_joint.shape[0])

    def joint_positions(self) -> np.ndarray:
        """[T, J, 3] source units: world position of every joint (forward kinematics of the globals)."""
        sk = self.skeleton
        pos = np.empty((self.n_frames, sk.n_joints, 3))
        pos[:, 0] = self.root_pos
        for j in range(1, sk.n_joints):
            p = sk.parents[j]
            pos[:, j] = pos[:, p] + rot.rotate(self.q_world_from_joint[:, p], sk.offsets[j])
        return pos

    def point_positions(self, points: list[str], joint_pos: np.ndarray | None = None) -> np.ndarray:
        """[T, P, 3] source units: world positions of named points (joints or ``"<joint>.end"``)."""
        if joint_pos is None:
            joint_pos = self.joint_positions()
        out = np.empty((self.n_frames, len(points), 3))
        for i, name in enumerate(points):
            j, off = self.skeleton._resolve(name)
            out[:, i] = joint_pos[:, j] + rot.rotate(self.q_world_from_joint[:, j], off)
        return out

    def slice(self, start: int, stop: int) -> SourceMotion:
        """Frames [start, stop) as a new SourceMotion."""
        return SourceMotion(self.skeleton, self.rate_hz, self.q_world_from_joint[start:stop], self.root_pos[start:stop])
