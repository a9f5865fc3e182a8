"""Acclaim AMC motion reader and the ASF skeleton's own forward kinematics.

An AMC file is a header (``#`` comments, ``:FULLY-SPECIFIED``, ``:DEGREES``), then per frame a
frame-number line and one line per bone with its dof values in the order the ASF declares them;
bones without dofs do not appear. Rotation of a bone from its values: ``M = R_last·…·R_first``
of the listed dofs (``Rz·Ry·Rx`` for ``rx ry rz``), applied in the bone's axis frame:
``L = C·M·C⁻¹`` and ``W_bone = W_parent·L`` (global rotation relative to the zero pose). The
root line holds the channels of the ASF root ``order`` (TX TY TZ RX RY RZ: translation in ASF
units, rotation ``Rz·Ry·Rx``). Root angles are not wrapped (−2443° occurs); they are turned into
rotations before anything is differenced, so the motion is continuous.

:func:`forward_kinematics` is the skeleton's own kinematics, written with rotation matrices
straight from the ASF definition; it validates the mapping onto our body, which goes through
:func:`source_motion` (quaternions) and :mod:`imocap.core.mocap.mapping`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from imocap.core import rotations as rot
from imocap.core.mocap.asf import Asf, elementary_matrix
from imocap.core.mocap.source import SourceMotion
from imocap.core.mocap.textfile import read_lines

#: Frame rate of CMU and HDM05 AMC files (the format does not store it).
AMC_RATE_HZ = 120.0


class AmcError(ValueError):
    """An AMC file that does not fit its ASF; the message names the file, frame and bone."""


@dataclass
class Amc:
    """Parsed AMC values. frame_numbers: [T] as written; values: bone (or ``"root"``) → [T, n]
    raw values in file units (angles in the ASF angle unit, root translation in ASF units)."""

    frame_numbers: np.ndarray
    values: dict[str, np.ndarray]
    path: str = ""

    @property
    def n_frames(self) -> int:
        return int(self.frame_numbers.shape[0])


def read_amc(path: str | Path, asf: Asf | None = None) -> Amc:
    """Parse an AMC file (``.amc``/``.amc.xz``; Latin-1 header bytes and mixed CRLF/LF are fine).

    With ``asf``, every bone line must carry as many values as the bone has dofs.
    """
    path = Path(path)
    lines = read_lines(path)
    frames: list[int] = []
    rows: dict[str, list[list[str]]] = {}
    seen: set[str] = set()
    for lineno, raw in enumerate(lines, 1):
        line = raw.strip()
        if not line or line[0] in "#:":
            continue
        if line.isdigit():
            frames.append(int(line))
            seen = set()
            continue
        tok = line.split()
        if not frames:
            raise AmcError(f"{path}:{lineno}: bone line before the first frame number")
        name = tok[0]
        if name in seen:
            raise AmcError(f"{path}:{lineno}: bone {name!r} appears twice in frame {frames[-1]}")
        seen.add(name)
        lst = rows.setdefault(name, [])
        if len(lst) != len(frames) - 1:
            raise AmcError(f"{path}:{lineno}: bone {name!r} is missing from an earlier frame (frame {frames[-1]})")
        lst.append(tok[1:])
    if not frames:
        raise AmcError(f"{path}: no frames found")
    values: dict[str, np.ndarray] = {}
    for name, lst in rows.items():
        if len(lst) != len(frames):
            raise AmcError(f"{path}: bone {name!r} is in {len(lst)} of {len(frames)} frames")
        try:
            arr = np.array(lst, dtype=float)
        except ValueError:
            raise AmcError(f"{path}: bone {name!r} has a varying number of values or a non-number") from None
        values[name] = arr.reshape(len(frames), -1)
    if asf is not None:
        expected = {"root": len(asf.root_order), **{b: len(bone.dofs) for b, bone in asf.bones.items() if bone.dofs}}
        for name, arr in values.items():
            if name not in expected:
                raise AmcError(f"{path}: bone {name!r} is not a bone with dofs in {asf.path}; is this the actor's ASF?")
            if arr.shape[1] != expected[name]:
                raise AmcError(
                    f"{path}: bone {name!r} has {arr.shape[1]} values per frame, the ASF declares {expected[name]}"
                )
        missing = sorted(set(expected) - set(values))
        if missing:
            raise AmcError(f"{path}: bones {missing} have dofs in the ASF but no values in the AMC")
    return Amc(np.array(frames), values, str(path))


def _root_channels(asf: Asf, amc: Amc) -> tuple[np.ndarray, list[tuple[str, np.ndarray]]]:
    """Root translation [T, 3] (ASF units) and the root rotation channels [(axis, angle rad [T])] in file order."""
    vals = amc.values["root"]
    trans = np.zeros((amc.n_frames, 3))
    rots: list[tuple[str, np.ndarray]] = []
    for k, ch in enumerate(asf.root_order):
        if ch[0] == "T":
            trans[:, "XYZ".index(ch[1])] = vals[:, k]
        elif ch[0] == "R":
            rots.append((ch[1], vals[:, k] * asf.angle_scale))
        else:
            raise AmcError(f"{asf.path}: root channel {ch!r} is not supported (use TX TY TZ RX RY RZ)")
    return trans, rots


def _dof_channels(asf: Asf, amc: Amc, bone: str) -> list[tuple[str, np.ndarray]]:
    """The rotation dofs of a bone as [(axis, angle rad [T])] in file order."""
    dofs = asf.bones[bone].dofs
    if not dofs:
        return []
    vals = amc.values[bone]
    out = []
    for k, d in enumerate(dofs):
        if d not in ("rx", "ry", "rz"):
            raise AmcError(f"{asf.path}: bone {bone!r} has dof {d!r}; only rotations rx ry rz are supported")
        out.append((d[1].upper(), vals[:, k] * asf.angle_scale))
    return out


def forward_kinematics(
    asf: Asf, amc: Amc
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The ASF skeleton's own forward kinematics, with rotation matrices.

    Returns (R_world [T, 3, 3], start [T, 3], end [T, 3]) per bone name and ``"root"`` (whose
    start and end are the root position), positions in ASF units, world axes of the file.
    ``W_root = C·M·C⁻¹``, ``W_bone = W_parent·C·M·C⁻¹``, ``end = start + W_bone·direction·length``.
    """
    T = amc.n_frames
    trans, root_rots = _root_channels(asf, amc)

    def dof_matrix(channels: list[tuple[str, np.ndarray]]) -> np.ndarray:
        M = np.broadcast_to(np.eye(3), (T, 3, 3)).copy()
        for axis, a in channels:
            M = elementary_matrix(axis, a) @ M
        return M

    C = asf.axis_matrix("root")
    R = {"root": C @ dof_matrix(root_rots) @ C.T}
    start = {"root": trans}
    end = {"root": trans}
    for b in asf.order():
        p = asf.parent[b]
        C = asf.axis_matrix(b)
        R[b] = R[p] @ (C @ dof_matrix(_dof_channels(asf, amc, b)) @ C.T)
        start[b] = end[p]
        end[b] = start[b] + np.einsum("tij,j->ti", R[b], asf.bones[b].vector)
    return R, start, end


def _channels_quat(channels: list[tuple[str, np.ndarray]], T: int) -> np.ndarray:
    """[T, 4] quaternion of R_last·…·R_first."""
    q = rot.identity((T,))
    for axis, a in channels:
        e = np.zeros((T, 4))
        e[:, 0] = np.cos(0.5 * a)
        e[:, 1 + "XYZ".index(axis)] = np.sin(0.5 * a)
        q = rot.mul(e, q)
    return q


def source_motion(asf: Asf, amc: Amc, rate_hz: float = AMC_RATE_HZ) -> SourceMotion:
    """The AMC motion on :meth:`Asf.source_skeleton` (global rotations as quaternions, root in ASF units)."""
    sk = asf.source_skeleton()
    T = amc.n_frames
    trans, root_rots = _root_channels(asf, amc)
    q_world = np.empty((T, sk.n_joints, 4))
    qc = asf.axis_quat("root")
    q_world[:, 0] = rot.mul(rot.mul(qc, _channels_quat(root_rots, T)), rot.conj(qc))
    for j in range(1, sk.n_joints):
        b = sk.names[j]
        qc = asf.axis_quat(b)
        local = rot.mul(rot.mul(qc, _channels_quat(_dof_channels(asf, amc, b), T)), rot.conj(qc))
        q_world[:, j] = rot.mul(q_world[:, sk.parents[j]], local)
    return SourceMotion(sk, rate_hz, q_world, trans)
