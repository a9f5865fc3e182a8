"""Acclaim ASF skeleton reader (CMU, HDM05).

An ASF file declares units, the root and a list of bones. Each bone has a rest ``direction``
(unit vector, world axes of the zero pose), a ``length``, an ``axis`` (three angles and an order,
e.g. ``0 0 20 XYZ``) that fixes the frame its degrees of freedom turn in, and ``dof`` (a subset of
``rx ry rz`` in file order). ``:hierarchy`` lists each parent with its children.

Conventions (as the shared data README states them, measured there against the files):

- The axis frame of a bone is ``C = R_c·R_b·R_a`` for ``axis a b c ABC`` (the first listed axis
  turns first, in fixed axes), e.g. ``C = Rz·Ry·Rx`` for ``XYZ``.
- Lengths and root translation are in ASF units; metres = value × 0.0254 / L where L is the
  declared ``:units length`` (0.45 for CMU and HDM05 → 0.056444 m per unit, the CMU FAQ's rule:
  the numbers are inches scaled by 0.45).
- Y is up; the zero pose is a T-pose (legs down and 20° outward, arms along ±X, toes to +Z), x
  to the body's left, so the axes are those of the SMPL frame.

The motion (AMC) and the skeleton's own forward kinematics are in :mod:`imocap.core.mocap.amc`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from imocap.core import rotations as rot
from imocap.core.mocap.source import SourceSkeleton
from imocap.core.mocap.textfile import read_lines

#: Metres per inch; ASF length units are inches / ``:units length`` (CMU FAQ).
INCH_M = 0.0254


class AsfError(ValueError):
    """An ASF file that cannot be read; the message names the file, the line and what to fix."""


@dataclass
class AsfBone:
    """One bone. direction: [3] unit vector (zero pose, world axes); length: ASF units;
    axis_deg: [3] angles of the dof frame (deg, in the order of ``axis_order``); axis_order: e.g.
    ``"XYZ"``; dofs: degrees of freedom in file order (``"rx"``, ``"ry"``, ``"rz"``; ``"tx"``… and
    ``"l"`` are read but not supported by the kinematics)."""

    name: str
    direction: np.ndarray
    length: float
    axis_deg: np.ndarray
    axis_order: str
    dofs: tuple[str, ...] = ()

    @property
    def vector(self) -> np.ndarray:
        """[3] ASF units: the bone from its start to its end in the zero pose."""
        return self.direction * self.length


@dataclass
class Asf:
    """A parsed ASF file.

    name: skeleton name; length_unit: declared ``:units length``; angle_unit: ``"deg"`` or
    ``"rad"``; root_order: channels of the root line in AMC files (e.g. TX TY TZ RX RY RZ);
    root_axis_order / root_orientation_deg: the root's axis frame; bones: name → bone in file
    order; parent: bone name → parent name (``"root"`` for bones on the root); path: source file.
    """

    name: str
    length_unit: float
    angle_unit: str
    root_order: tuple[str, ...]
    root_axis_order: str
    root_orientation_deg: np.ndarray
    root_position: np.ndarray
    bones: dict[str, AsfBone]
    parent: dict[str, str]
    path: str = ""
    children: dict[str, list[str]] = field(default_factory=dict)

    @property
    def units_to_m(self) -> float:
        """Metres per ASF length unit (0.056444 for ``length 0.45``)."""
        return INCH_M / self.length_unit

    @property
    def angle_scale(self) -> float:
        """Radians per file angle unit."""
        return np.pi / 180.0 if self.angle_unit.startswith("deg") else 1.0

    def order(self) -> list[str]:
        """Bone names, parents before children (depth-first from the root, hierarchy order)."""
        out: list[str] = []
        stack = list(reversed(self.children.get("root", [])))
        while stack:
            b = stack.pop()
            out.append(b)
            stack.extend(reversed(self.children.get(b, [])))
        return out

    def axis_matrix(self, bone: str) -> np.ndarray:
        """[3, 3] C = R_world_from_axis of a bone's dof frame (``"root"`` for the root)."""
        if bone == "root":
            angles, order = self.root_orientation_deg, self.root_axis_order
        else:
            angles, order = self.bones[bone].axis_deg, self.bones[bone].axis_order
        return axis_angles_matrix(np.asarray(angles) * self.angle_scale, order)

    def axis_quat(self, bone: str) -> np.ndarray:
        """[4] q_world_from_axis of a bone's dof frame."""
        return rot.from_matrix(self.axis_matrix(bone))

    def source_skeleton(self) -> SourceSkeleton:
        """The skeleton as source joints: ``root`` and one joint at the start of each bone.

        A bone's offset from its parent joint is the parent bone's vector (0 for bones on the
        root); leaf bones get an end site at their own vector. Offsets are in ASF units.
        """
        names = ["root", *self.order()]
        index = {n: i for i, n in enumerate(names)}
        parents = [-1]
        offsets = [np.zeros(3)]
        end_sites: dict[int, np.ndarray] = {}
        for b in names[1:]:
            p = self.parent[b]
            parents.append(index[p])
            offsets.append(np.zeros(3) if p == "root" else self.bones[p].vector)
            if not self.children.get(b):
                end_sites[index[b]] = self.bones[b].vector
        return SourceSkeleton(names, parents, np.array(offsets), end_sites, self.units_to_m, "asf")

    def zero_pose_height_m(self) -> float:
        """m, vertical extent of the zero pose from the lowest bone end to the highest (toe to head)."""
        sk = self.source_skeleton()
        pts = [sk.rest_positions()] + [sk.rest_point(sk.names[j] + ".end")[None] for j in sk.end_sites]
        y = np.concatenate(pts)[:, 1]
        return float((y.max() - y.min()) * self.units_to_m)


def elementary_matrix(axis: str, angle: np.ndarray) -> np.ndarray:
    """[..., 3, 3] rotation matrix about coordinate axis ``"X"``/``"Y"``/``"Z"`` by angle [...] rad."""
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    rows = {
        "X": [[o, z, z], [z, c, -s], [z, s, c]],
        "Y": [[c, z, s], [z, o, z], [-s, z, c]],
        "Z": [[c, -s, z], [s, c, z], [z, z, o]],
    }[axis.upper()]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def axis_angles_matrix(angles_rad: np.ndarray, order: str) -> np.ndarray:
    """[3, 3] matrix of an ASF ``axis`` line: angles in the order of ``order``, first axis turns first.

    ``axis a b c XYZ`` → ``Rz(c)·Ry(b)·Rx(a)``.
    """
    R = np.eye(3)
    for ax, a in zip(order.upper(), angles_rad, strict=True):
        R = elementary_matrix(ax, a) @ R
    return R


def _floats(tokens: list[str], n: int, where: str) -> np.ndarray:
    try:
        vals = [float(t) for t in tokens[:n]]
    except ValueError:
        raise AsfError(f"{where}: expected {n} numbers, got {' '.join(tokens)!r}") from None
    if len(vals) != n:
        raise AsfError(f"{where}: expected {n} numbers, got {' '.join(tokens)!r}")
    return np.array(vals)


def read_asf(path: str | Path) -> Asf:
    """Parse an ASF file (``.asf`` or ``.asf.xz``; CRLF or LF) into an :class:`Asf`."""
    path = Path(path)
    lines = read_lines(path)
    section = ""
    length_unit, angle_unit = 1.0, "deg"
    root_order: tuple[str, ...] = ("TX", "TY", "TZ", "RX", "RY", "RZ")
    root_axis, root_orient, root_pos = "XYZ", np.zeros(3), np.zeros(3)
    name = path.name
    bones: dict[str, AsfBone] = {}
    parent: dict[str, str] = {}
    children: dict[str, list[str]] = {}
    cur: dict | None = None

    def finish_bone(lineno: int) -> None:
        nonlocal cur
        if cur is None:
            return
        where = f"{path}:{lineno}"
        for key in ("name", "direction", "length"):
            if key not in cur:
                raise AsfError(f"{where}: bone block without '{key}'")
        d = np.asarray(cur["direction"], dtype=float)
        n = np.linalg.norm(d)
        if n < 1e-12 and cur["length"] > 0:
            raise AsfError(f"{where}: bone {cur['name']!r} has a zero direction")
        bones[cur["name"]] = AsfBone(
            cur["name"],
            d / max(n, 1e-12),
            float(cur["length"]),
            np.asarray(cur.get("axis", np.zeros(3))),
            cur.get("axis_order", "XYZ"),
            tuple(cur.get("dof", ())),
        )
        cur = None

    for lineno, raw in enumerate(lines, 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        tok = line.split()
        where = f"{path}:{lineno}"
        if tok[0].startswith(":"):
            section = tok[0][1:].lower()
            if section == "name" and len(tok) > 1:
                name = tok[1]
            continue
        if section == "units":
            if tok[0] == "length":
                length_unit = float(tok[1])
            elif tok[0] == "angle":
                angle_unit = tok[1].lower()
        elif section == "root":
            if tok[0] == "order":
                root_order = tuple(t.upper() for t in tok[1:])
            elif tok[0] == "axis":
                root_axis = tok[1].upper()
            elif tok[0] == "position":
                root_pos = _floats(tok[1:], 3, where)
            elif tok[0] == "orientation":
                root_orient = _floats(tok[1:], 3, where)
        elif section == "bonedata":
            if tok[0] == "begin":
                cur = {}
            elif tok[0] == "end":
                finish_bone(lineno)
            elif cur is None:
                raise AsfError(f"{where}: bone data outside a begin/end block")
            elif tok[0] == "name":
                cur["name"] = tok[1]
            elif tok[0] == "direction":
                cur["direction"] = _floats(tok[1:], 3, where)
            elif tok[0] == "length":
                cur["length"] = float(tok[1])
            elif tok[0] == "axis":
                cur["axis"] = _floats(tok[1:], 3, where)
                cur["axis_order"] = tok[4].upper() if len(tok) > 4 else "XYZ"
            elif tok[0] == "dof":
                cur["dof"] = [t.lower() for t in tok[1:]]
            # id, bodymass, cofmass, limits (and their continuation lines) are not needed.
        elif section == "hierarchy":
            if tok[0] in ("begin", "end"):
                continue
            children.setdefault(tok[0], []).extend(tok[1:])
            for c in tok[1:]:
                parent[c] = tok[0]
    if np.any(np.abs(root_orient) > 1e-9):
        raise AsfError(f"{path}: root orientation {root_orient} is not supported (all CMU/HDM05 files have 0 0 0)")
    for b in bones:
        if b not in parent:
            raise AsfError(f"{path}: bone {b!r} is not in :hierarchy; add it under its parent")
    for c, p in parent.items():
        if c not in bones:
            raise AsfError(f"{path}: :hierarchy names {c!r} (child of {p!r}) but there is no such bone")
    asf = Asf(name, length_unit, angle_unit, root_order, root_axis, root_orient, root_pos, bones, parent, str(path))
    asf.children = children
    return asf
