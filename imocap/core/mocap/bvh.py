"""BVH reader and writer (symmetric: what :func:`write_bvh` writes, :func:`read_bvh` reads back exactly).

BVH semantics used here (those of the Biovision format as MotionBuilder, Blender and the CMU
conversions use it): a joint's local transform is ``T(offset + position channels) · R``, where
``R`` is the product of its rotation channels in the order they are listed (``Zrotation
Xrotation Yrotation`` → ``R = Rz·Rx·Ry``, i.e. the intrinsic Euler order ``"ZXY"`` of
:func:`imocap.core.rotations.from_euler`), angles in degrees. A joint's rotation carries its
children: ``pos_child = pos_joint + G_joint · offset_child`` with ``G = G_parent · R``. Any channel
order and any subset of channels is read; the writer takes the order per joint.

Parsing is whitespace-based, so CRLF/LF/mixed line endings and a TAB after ``Frames:`` are fine.
"""

from __future__ import annotations

import lzma
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_NAMES, PARENTS
from imocap.core.body.motion import Motion
from imocap.core.body.skeleton import LEAF_DIRECTIONS
from imocap.core.mocap.source import SourceMotion, SourceSkeleton
from imocap.core.mocap.textfile import read_text

_POS = {"Xposition": 0, "Yposition": 1, "Zposition": 2}
_ROT = {"Xrotation": "X", "Yrotation": "Y", "Zrotation": "Z"}


class BvhError(ValueError):
    """A BVH file that cannot be read or written; the message names the file and what is wrong."""


@dataclass
class Bvh:
    """A BVH file's content.

    names: [J] joint names (0 is the ROOT); parents: [J] (−1 root), parents first; offsets: [J, 3]
    file units; channels: per joint, its channel names in file order; end_sites: joint index →
    [3] End Site offset; frame_time: s; values: [T, C] channel values in file order (degrees and
    file units).
    """

    names: list[str]
    parents: list[int]
    offsets: np.ndarray
    channels: list[tuple[str, ...]]
    end_sites: dict[int, np.ndarray] = field(default_factory=dict)
    frame_time: float = 1.0 / 120.0
    values: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    @property
    def n_frames(self) -> int:
        return int(self.values.shape[0])

    @property
    def rate_hz(self) -> float:
        """Frame rate from the header (1 / Frame Time)."""
        return 1.0 / self.frame_time

    def channel_start(self) -> list[int]:
        """Column of each joint's first channel in ``values``."""
        starts, c = [], 0
        for ch in self.channels:
            starts.append(c)
            c += len(ch)
        return starts

    def local_rotations(self) -> np.ndarray:
        """[T, J, 4] q_parent_from_joint of every joint from its rotation channels (identity if none)."""
        T, J = self.n_frames, len(self.names)
        q = np.empty((T, J, 4))
        for j, (start, chans) in enumerate(zip(self.channel_start(), self.channels, strict=True)):
            qj = rot.identity((T,))
            for k, ch in enumerate(chans):
                if ch in _ROT:
                    a = np.radians(self.values[:, start + k])
                    e = np.zeros((T, 4))
                    e[:, 0] = np.cos(0.5 * a)
                    e[:, 1 + "XYZ".index(_ROT[ch])] = np.sin(0.5 * a)
                    qj = rot.mul(qj, e)
            q[:, j] = qj
        return q

    def local_translations(self) -> np.ndarray:
        """[T, J, 3] file units: offset plus position channels of every joint."""
        T = self.n_frames
        t = np.broadcast_to(self.offsets, (T, len(self.names), 3)).copy()
        for j, (start, chans) in enumerate(zip(self.channel_start(), self.channels, strict=True)):
            for k, ch in enumerate(chans):
                if ch in _POS:
                    t[:, j, _POS[ch]] += self.values[:, start + k]
        return t

    def forward_kinematics(self) -> tuple[np.ndarray, np.ndarray]:
        """The file's own kinematics: (q_world_from_joint [T, J, 4], position [T, J, 3] file units)."""
        lq, lt = self.local_rotations(), self.local_translations()
        gq, gp = np.empty_like(lq), np.empty_like(lt)
        for j, p in enumerate(self.parents):
            if p < 0:
                gq[:, j], gp[:, j] = lq[:, j], lt[:, j]
            else:
                gq[:, j] = rot.mul(gq[:, p], lq[:, j])
                gp[:, j] = gp[:, p] + rot.rotate(gq[:, p], lt[:, j])
        return gq, gp

    def source_skeleton(self, units_to_m: float | None = None) -> SourceSkeleton:
        """The rest skeleton (file units); a non-root joint with position channels must not move."""
        off = self.offsets.copy()
        lt = self.local_translations()
        for j in range(1, len(self.names)):
            if any(ch in _POS for ch in self.channels[j]):
                if self.n_frames and np.ptp(lt[:, j], axis=0).max() > 1e-6:
                    raise BvhError(
                        f"joint {self.names[j]!r} translates during the motion; the body model has fixed segments"
                    )
                if self.n_frames:
                    off[j] = lt[0, j]
        return SourceSkeleton(self.names, self.parents, off, dict(self.end_sites), units_to_m, "bvh")

    def source_motion(self, rate_hz: float | None = None) -> SourceMotion:
        """The motion as global rotations relative to the rest pose, root position in file units."""
        gq, gp = self.forward_kinematics()
        return SourceMotion(self.source_skeleton(), rate_hz or self.rate_hz, gq, gp[:, 0])

    def slice(self, start: int, stop: int) -> Bvh:
        """Frames [start, stop) as a new Bvh."""
        return Bvh(
            list(self.names),
            list(self.parents),
            self.offsets.copy(),
            list(self.channels),
            dict(self.end_sites),
            self.frame_time,
            self.values[start:stop].copy(),
        )


def _tokens(text: str) -> list[str]:
    return text.split()


def parse_bvh(text: str, where: str = "<bvh>") -> Bvh:
    """Parse BVH text (see :func:`read_bvh`)."""
    head, sep, motion = text.partition("MOTION")
    if not sep:
        raise BvhError(f"{where}: no MOTION section")
    tok = _tokens(head)
    if not tok or tok[0] != "HIERARCHY":
        raise BvhError(f"{where}: does not start with HIERARCHY")
    names: list[str] = []
    parents: list[int] = []
    offsets: list[np.ndarray] = []
    channels: list[tuple[str, ...]] = []
    end_sites: dict[int, np.ndarray] = {}
    stack: list[int] = []  # joint indices; -2 marks an End Site block
    i = 1

    def need(n: int) -> None:
        if i + n > len(tok):
            raise BvhError(f"{where}: hierarchy ends early")

    def floats(k: int, n: int) -> np.ndarray:
        try:
            return np.array([float(x) for x in tok[k : k + n]])
        except ValueError:
            raise BvhError(f"{where}: expected {n} numbers after {tok[k - 1]!r}, got {tok[k : k + n]}") from None

    while i < len(tok):
        t = tok[i]
        if t in ("ROOT", "JOINT"):
            need(2)
            if (t == "ROOT") != (not stack):
                raise BvhError(f"{where}: {t} {tok[i + 1]} in the wrong place")
            names.append(tok[i + 1])
            parents.append(stack[-1] if stack else -1)
            offsets.append(np.zeros(3))
            channels.append(())
            i += 2
            if tok[i] != "{":
                raise BvhError(f"{where}: expected '{{' after {t} {names[-1]}")
            stack.append(len(names) - 1)
            i += 1
        elif t == "End":
            if i + 2 >= len(tok) or tok[i + 1] != "Site" or tok[i + 2] != "{":
                raise BvhError(f"{where}: malformed End Site")
            if not stack or stack[-1] < 0:
                raise BvhError(f"{where}: End Site outside a joint")
            j = stack[-1]
            if i + 6 >= len(tok) or tok[i + 3] != "OFFSET":
                raise BvhError(f"{where}: End Site of {names[j]!r} needs an OFFSET")
            end_sites[j] = floats(i + 4, 3)
            if tok[i + 7] != "}":
                raise BvhError(f"{where}: End Site of {names[j]!r} not closed")
            i += 8
        elif t == "OFFSET":
            need(4)
            offsets[stack[-1]] = floats(i + 1, 3)
            i += 4
        elif t == "CHANNELS":
            need(2)
            n = int(tok[i + 1])
            chans = tuple(tok[i + 2 : i + 2 + n])
            bad = [c for c in chans if c not in _POS and c not in _ROT]
            if bad or len(chans) != n:
                raise BvhError(f"{where}: joint {names[stack[-1]]!r} has unknown channels {bad or chans}")
            channels[stack[-1]] = chans
            i += 2 + n
        elif t == "}":
            if not stack:
                raise BvhError(f"{where}: unbalanced '}}'")
            stack.pop()
            i += 1
        else:
            raise BvhError(f"{where}: unexpected {t!r} in HIERARCHY")
    if stack:
        raise BvhError(f"{where}: HIERARCHY has unclosed braces")
    if not names:
        raise BvhError(f"{where}: no ROOT joint")
    # MOTION: "Frames:" N "Frame Time:" dt, then numbers.
    mt = motion.split(None, 5)
    if len(mt) < 5 or mt[0] != "Frames:" or mt[2] != "Frame" or mt[3] != "Time:":
        raise BvhError(f"{where}: MOTION must start with 'Frames: N' and 'Frame Time: dt'")
    n_frames = int(mt[1])
    frame_time = float(mt[4])
    n_ch = sum(len(c) for c in channels)
    body = mt[5] if len(mt) > 5 else ""
    data = np.array(body.split(), dtype=float) if body.strip() else np.zeros(0)
    if data.size != n_frames * n_ch:
        raise BvhError(
            f"{where}: {data.size} motion values, expected Frames × channels = {n_frames} × {n_ch} = {n_frames * n_ch}"
        )
    return Bvh(names, parents, np.array(offsets), channels, end_sites, frame_time, data.reshape(n_frames, n_ch))


def read_bvh(path: str | Path) -> Bvh:
    """Read a BVH file (``.bvh`` or ``.bvh.xz``), any channel order, any line endings."""
    return parse_bvh(read_text(path), str(path))


def _num(x: float, decimals: int | None) -> str:
    """x exactly (decimals None) or rounded; a value that rounds to zero is written 0, never -0."""
    if decimals is None:
        return repr(float(x))
    return f"{x if abs(x) > 0.5 * 10.0**-decimals else 0.0:.{decimals}f}"


def format_bvh(bvh: Bvh, decimals: int | None = None) -> str:
    """BVH text of ``bvh``. decimals: None writes every number exactly (shortest round-trip repr)."""
    children: dict[int, list[int]] = {}
    for j, p in enumerate(bvh.parents):
        children.setdefault(p, []).append(j)
    out = ["HIERARCHY"]

    def vec(v: np.ndarray) -> str:
        return " ".join(_num(x, decimals) for x in v)

    def write(j: int, depth: int) -> None:
        ind = "\t" * depth
        out.append(f"{ind}{'ROOT' if bvh.parents[j] < 0 else 'JOINT'} {bvh.names[j]}")
        out.append(f"{ind}{{")
        out.append(f"{ind}\tOFFSET {vec(bvh.offsets[j])}")
        if bvh.channels[j]:
            out.append(f"{ind}\tCHANNELS {len(bvh.channels[j])} {' '.join(bvh.channels[j])}")
        for c in children.get(j, []):
            write(c, depth + 1)
        if j in bvh.end_sites:
            out.append(f"{ind}\tEnd Site")
            out.append(f"{ind}\t{{")
            out.append(f"{ind}\t\tOFFSET {vec(bvh.end_sites[j])}")
            out.append(f"{ind}\t}}")
        out.append(f"{ind}}}")

    roots = children.get(-1, [])
    if len(roots) != 1 or roots[0] != 0:
        raise BvhError("a BVH needs exactly one root, joint 0")
    # Joints must be written depth-first in index order so that reading gives the same order.
    order: list[int] = []
    stack = [0]
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(reversed(children.get(j, [])))
    if order != list(range(len(bvh.names))):
        raise BvhError("joints must be numbered depth-first (parents first, children in file order)")
    write(0, 0)
    out.append("MOTION")
    out.append(f"Frames: {bvh.n_frames}")
    out.append(f"Frame Time: {repr(float(bvh.frame_time))}")
    out.extend(" ".join(_num(x, decimals) for x in row) for row in bvh.values.tolist())
    return "\n".join(out) + "\n"


def write_bvh(path: str | Path, bvh: Bvh, decimals: int | None = None) -> None:
    """Write a BVH file (``.xz`` suffix compresses). decimals: None = exact round trip (see :func:`format_bvh`)."""
    text = format_bvh(bvh, decimals).encode("ascii")
    path = Path(path)
    path.write_bytes(lzma.compress(text) if path.suffix == ".xz" else text)


#: File units per metre of the BVH files written from a Motion (centimetres, as most BVH tools expect).
IMOCAP_BVH_UNITS_PER_M = 100.0


def motion_to_bvh(motion: Motion, order: str = "ZXY", units_per_m: float = IMOCAP_BVH_UNITS_PER_M) -> Bvh:
    """Our body as a BVH: the 24 SMPL joints under their SMPL names, SMPL frame (y up).

    Root: 6 channels (position in file units, then rotation); other joints: 3 rotation channels in
    ``order`` (intrinsic, e.g. ``"ZXY"`` → ``Zrotation Xrotation Yrotation``). Offsets are the
    motion's, leaf joints get an End Site 5 cm along their T-pose direction. The shipped mapping
    ``imocap_bvh`` reads it back into the same Motion.
    """
    order = order.upper()
    if sorted(order) != ["X", "Y", "Z"]:
        raise BvhError(f"BVH rotation order must use X, Y and Z once each (e.g. 'ZXY'), got {order!r}")
    rch = tuple(f"{a}rotation" for a in order)
    channels = [("Xposition", "Yposition", "Zposition", *rch)] + [rch] * (len(JOINT_NAMES) - 1)
    # Depth-first numbering for the file; SMPL order is breadth-first, so permute.
    children: dict[int, list[int]] = {}
    for j, p in enumerate(PARENTS):
        children.setdefault(p, []).append(j)
    dfs: list[int] = []
    stack = [0]
    while stack:
        j = stack.pop()
        dfs.append(j)
        stack.extend(reversed(children.get(j, [])))
    pos_in_file = {j: k for k, j in enumerate(dfs)}
    names = [JOINT_NAMES[j] for j in dfs]
    parents = [-1 if PARENTS[j] < 0 else pos_in_file[PARENTS[j]] for j in dfs]
    offsets = motion.offsets[dfs] * units_per_m
    offsets[0] = 0.0
    end_sites = {
        pos_in_file[j]: np.asarray(LEAF_DIRECTIONS[JOINT_NAMES[j]]) * 0.05 * units_per_m
        for j in range(len(JOINT_NAMES))
        if j not in children
    }
    eul = np.degrees(rot.as_euler(motion.joint_quats(), order))  # [T, 24, 3]
    vals = [motion.root_pos * units_per_m, eul[:, 0]] + [eul[:, j] for j in dfs[1:]]
    return Bvh(names, parents, offsets, channels, end_sites, 1.0 / motion.rate_hz, np.concatenate(vals, axis=1))
