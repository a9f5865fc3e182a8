"""Mapping a source skeleton onto the SMPL-style 24-joint body, driven by a JSON mapping file.

A new skeleton is supported by writing a mapping file (``imocap/core/mocap/mappings/*.json`` or
any path), no code. Format (see docs/data.md, "Mapping files")::

    {
      "name": "cmu_asf",                      # what load_motion(mapping=...) calls it
      "description": "...",
      "format": "asf",                        # "asf" or "bvh": which reader's skeletons it fits
      "identify_by": ["lfemur", "lowerback"], # source joints that identify the skeleton (auto-pick)
      "units_to_m": null,                     # metres per source unit; null: the file's own (ASF)
      "axes_smpl_from_source": [[1,0,0],[0,1,0],[0,0,1]],  # R with v_smpl = R v_source
      "reference_skeleton": "mocap/cmu_amc/01/01.asf.xz",  # under the data dir; the stored
                                              # corrections were derived from it
      "correction_check_deg": 30,             # derived vs stored correction must agree this well
      "joints": {                             # all 24 SMPL joints
        "left_hip": {"rot": "lfemur", "pos": "lfemur", "aim": "ltibia",
                     "rest_correction": [w, x, y, z]},
        ...
      }
    }

Per SMPL joint: ``rot`` is the source joint whose global rotation the SMPL joint takes (null:
the same source rotation as its SMPL parent, i.e. no motion of its own); ``pos`` is the source
point (joint, or ``"<joint>.end"`` for an end site) where the SMPL joint sits; ``aim`` is the source
point its segment points at in the source rest pose; ``rest_correction`` is the rest-pose
correction K: a quaternion, or ``"parent"`` for K = the SMPL parent's K, which makes the
joint's local rotation identity whenever the source joint is at rest relative to its parent
(used for source segments whose geometry is a modelling artefact, e.g. the Daz collar bone that
runs down from the neck base; without ``rot`` and ``aim`` this is the default).

The mapping (all in the SMPL frame, after ``axes``): the global rotation of SMPL joint j is
``Q_j = W_rot(j) · K_j``, where W is the source's global rotation relative to its rest pose. K_j
turns our T-pose direction of the segment (:func:`imocap.core.body.skeleton.rest_directions`)
onto the direction from ``pos`` to ``aim`` in the source's rest pose (shortest arc), so a source
limb and our limb point the same way: the ASF legs stand 20° outward in its zero pose, so our hips
get K = 20° about z and the ASF zero pose becomes 20° hip abduction on our body. When ``aim`` is
set, K is derived from each file's own skeleton at load time (subjects differ: foot angles,
spine curvature) and the stored value, derived from the reference skeleton by
``python -m imocap.core.mocap derive <mapping.json>``, is the check: a derived K more than
``correction_check_deg`` from it means the mapping does not fit the file. Without ``aim``, the
stored K is used as given (identity for a rest pose that already is our T-pose).

The rest offsets of the mapped body are the source's own: ``offset_j = K_parent⁻¹ · (P_pos(j) −
P_pos(parent))`` in metres. With these offsets our forward kinematics reproduces the source joint
positions exactly whenever the source path from ``pos(parent)`` to ``pos(j)`` moves rigidly with
``rot(parent)`` (true for every shipped mapping; :func:`position_residual` measures it).
Retargeting (:mod:`imocap.core.mocap.retarget`) then swaps in our segment lengths.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_NAMES, N_JOINTS, PARENTS
from imocap.core.body.motion import Motion
from imocap.core.body.skeleton import rest_directions
from imocap.core.mocap.continuity import continuous_rotvec
from imocap.core.mocap.source import SourceMotion, SourceSkeleton

MAPPINGS_DIR = Path(__file__).parent / "mappings"

_JOINT_KEYS = {"rot", "pos", "aim", "rest_correction", "note"}
_TOP_KEYS = {
    "name",
    "description",
    "format",
    "identify_by",
    "units_to_m",
    "axes_smpl_from_source",
    "reference_skeleton",
    "correction_check_deg",
    "joints",
    "note",
}


class MappingError(ValueError):
    """A mapping file that is malformed or does not fit a skeleton; the message says what to change."""


@dataclass(frozen=True)
class JointMap:
    """How one SMPL joint is taken from the source (see the module docstring)."""

    rot: str | None
    pos: str
    aim: str | None
    rest_correction: tuple[float, float, float, float] | str


@dataclass(frozen=True)
class Mapping:
    """A parsed mapping file. axes: [3, 3] R_smpl_from_source (orthogonal); joints: SMPL name → JointMap."""

    name: str
    description: str
    format: str
    identify_by: tuple[str, ...]
    units_to_m: float | None
    axes: np.ndarray
    joints: dict[str, JointMap]
    reference_skeleton: str | None
    correction_check_deg: float
    path: str

    def rot_source(self, joint: int) -> str:
        """Source joint whose rotation SMPL joint ``joint`` follows (its own, or the nearest SMPL ancestor's)."""
        j = joint
        while self.joints[JOINT_NAMES[j]].rot is None:
            j = PARENTS[j]
        return self.joints[JOINT_NAMES[j]].rot  # type: ignore[return-value]

    def points(self) -> list[str]:
        """Every source point the mapping refers to (for checking a skeleton)."""
        pts = []
        for jm in self.joints.values():
            pts += [p for p in (jm.rot, jm.pos, jm.aim) if p is not None]
        return sorted(set(pts))

    def fits(self, skeleton: SourceSkeleton) -> bool:
        """Whether the skeleton has this mapping's format and all its identifying joints."""
        return skeleton.kind == self.format and all(n in skeleton.names for n in self.identify_by)

    def stored_corrections(self) -> np.ndarray:
        """[24, 4] the rest corrections written in the file, SMPL order (``"parent"`` resolved)."""
        K = np.zeros((N_JOINTS, 4))
        for j, n in enumerate(JOINT_NAMES):
            c = self.joints[n].rest_correction
            K[j] = K[PARENTS[j]] if isinstance(c, str) else c
        return K


def parse_mapping(doc: dict, path: str) -> Mapping:
    """The Mapping of a mapping file's JSON document ``doc``; ``path`` names the file in errors."""
    where = f"mapping file {path}"
    unknown = set(doc) - _TOP_KEYS
    if unknown:
        raise MappingError(f"{where}: unknown keys {sorted(unknown)} (allowed: {sorted(_TOP_KEYS)})")
    for key in ("name", "format", "joints"):
        if key not in doc:
            raise MappingError(f"{where}: missing '{key}'")
    if doc["format"] not in ("asf", "bvh"):
        raise MappingError(f"{where}: format must be 'asf' or 'bvh', got {doc['format']!r}")
    axes = np.asarray(doc.get("axes_smpl_from_source", np.eye(3)), dtype=float)
    if axes.shape != (3, 3) or not np.allclose(axes @ axes.T, np.eye(3), atol=1e-6):
        raise MappingError(f"{where}: axes_smpl_from_source must be an orthogonal 3×3 matrix, got {axes.tolist()}")
    joints_doc = doc["joints"]
    missing = [n for n in JOINT_NAMES if n not in joints_doc]
    extra = [n for n in joints_doc if n not in JOINT_NAMES]
    if missing or extra:
        raise MappingError(
            f"{where}: 'joints' must name exactly the 24 SMPL joints; missing {missing}, unknown {extra}"
        )
    joints: dict[str, JointMap] = {}
    for n in JOINT_NAMES:
        e = joints_doc[n]
        bad = set(e) - _JOINT_KEYS
        if bad:
            raise MappingError(f"{where}: joint {n!r} has unknown keys {sorted(bad)} (allowed: {sorted(_JOINT_KEYS)})")
        if "pos" not in e:
            raise MappingError(f"{where}: joint {n!r} needs 'pos' (the source point where it sits)")
        if n == "pelvis" and not e.get("rot"):
            raise MappingError(f"{where}: pelvis needs 'rot' (the source root joint)")
        default = "parent" if e.get("rot") is None and e.get("aim") is None else [1.0, 0.0, 0.0, 0.0]
        c = e.get("rest_correction", default)
        if c == "parent":
            if n == "pelvis":
                raise MappingError(f"{where}: pelvis has no parent; give its rest_correction as [w, x, y, z]")
            corr: tuple[float, float, float, float] | str = "parent"
        else:
            q = np.asarray(c, dtype=float)
            if q.shape != (4,) or abs(np.linalg.norm(q) - 1.0) > 1e-4:
                raise MappingError(
                    f'{where}: joint {n!r} rest_correction must be a unit quaternion [w, x, y, z] or "parent"'
                )
            corr = tuple(rot.normalize(q).tolist())
        joints[n] = JointMap(e.get("rot"), e["pos"], e.get("aim"), corr)
    units = doc.get("units_to_m")
    return Mapping(
        name=doc["name"],
        description=doc.get("description", ""),
        format=doc["format"],
        identify_by=tuple(doc.get("identify_by", ())),
        units_to_m=None if units is None else float(units),
        axes=axes,
        joints=joints,
        reference_skeleton=doc.get("reference_skeleton"),
        correction_check_deg=float(doc.get("correction_check_deg", 30.0)),
        path=path,
    )


def load_mapping(name_or_path: str | Path) -> Mapping:
    """A mapping by shipped name (``cmu_asf``, ``cmu_bvh31``, ``daz_dance_bvh``, ``imocap_bvh``) or JSON path."""
    p = Path(name_or_path)
    if not p.suffix:
        p = MAPPINGS_DIR / f"{name_or_path}.json"
        if not p.exists():
            names = ", ".join(m.name for m in shipped_mappings())
            raise MappingError(f"no shipped mapping named {name_or_path!r} (shipped: {names}); or pass a JSON path")
    try:
        doc = json.loads(p.read_text())
    except json.JSONDecodeError as e:
        raise MappingError(f"mapping file {p}: not valid JSON ({e})") from None
    return parse_mapping(doc, str(p))


def shipped_mappings() -> list[Mapping]:
    """Every mapping in ``imocap/core/mocap/mappings/``, sorted by file name."""
    return [parse_mapping(json.loads(p.read_text()), str(p)) for p in sorted(MAPPINGS_DIR.glob("*.json"))]


def find_mapping(skeleton: SourceSkeleton) -> Mapping:
    """The shipped mapping that fits a skeleton (format and identifying joints); the most specific wins."""
    fits = [m for m in shipped_mappings() if m.fits(skeleton)]
    if not fits:
        raise MappingError(
            f"no shipped mapping fits this {skeleton.kind} skeleton (joints: {', '.join(skeleton.names)}); "
            "write a mapping file (docs/data.md, 'Mapping files') and pass mapping=<path>"
        )
    fits.sort(key=lambda m: -len(m.identify_by))
    if len(fits) > 1 and len(fits[0].identify_by) == len(fits[1].identify_by):
        raise MappingError(
            f"mappings {fits[0].name!r} and {fits[1].name!r} both fit this skeleton; pass mapping= to choose"
        )
    return fits[0]


def _check_points(mapping: Mapping, skeleton: SourceSkeleton) -> None:
    missing = [p for p in mapping.points() if not skeleton.has_point(p)]
    if missing:
        raise MappingError(
            f"mapping {mapping.name!r} ({mapping.path}) refers to {missing}, which this {skeleton.kind} skeleton "
            f"lacks (joints: {', '.join(skeleton.names)}); is it the right mapping?"
        )


def _proper(axes: np.ndarray) -> np.ndarray:
    """[4] quaternion of the proper rotation ±axes (a reflection conjugates rotations like −axes)."""
    return rot.from_matrix(axes * np.sign(np.linalg.det(axes)))


def derive_corrections(mapping: Mapping, skeleton: SourceSkeleton, check: bool = True) -> np.ndarray:
    """[24, 4] rest corrections K (SMPL order) for a skeleton.

    Joints with ``aim``: shortest arc from our T-pose segment direction onto the source's rest
    direction pos → aim (in SMPL axes). Others: the stored correction. With ``check``, a derived K
    farther than ``correction_check_deg`` from the stored one raises :class:`MappingError`.
    """
    _check_points(mapping, skeleton)
    dirs = rest_directions()
    stored = mapping.stored_corrections()
    K = stored.copy()
    for j, n in enumerate(JOINT_NAMES):
        jm = mapping.joints[n]
        if jm.aim is None:
            if isinstance(jm.rest_correction, str):
                K[j] = K[PARENTS[j]]  # "parent": local rotation identity in the source rest pose
            continue
        d = mapping.axes @ (skeleton.rest_point(jm.aim) - skeleton.rest_point(jm.pos))
        if np.linalg.norm(d) < 1e-9:
            raise MappingError(
                f"mapping {mapping.name!r}: joint {n!r} aims at {jm.aim!r}, which coincides with its pos "
                f"{jm.pos!r} in this skeleton; aim at a point farther along the segment"
            )
        K[j] = rot.from_two_vectors(dirs[j], d)
        if check:
            off = np.degrees(rot.angle_between(K[j], stored[j]))
            if off > mapping.correction_check_deg:
                raise MappingError(
                    f"mapping {mapping.name!r}: joint {n!r} rest direction ({jm.pos} → {jm.aim}) is {off:.0f}° from "
                    f"the mapping's reference (limit {mapping.correction_check_deg:.0f}°): the mapping does not fit "
                    "this skeleton; check the joint names or re-derive the mapping"
                )
    return K


def _units(mapping: Mapping, skeleton: SourceSkeleton) -> float:
    units = mapping.units_to_m if mapping.units_to_m is not None else skeleton.units_to_m
    if units is None:
        raise MappingError(
            f'mapping {mapping.name!r} has no units_to_m and the file declares no units; add "units_to_m" to it'
        )
    return units


def mapped_offsets(mapping: Mapping, skeleton: SourceSkeleton, K: np.ndarray | None = None) -> np.ndarray:
    """[24, 3] m: rest offsets of the mapped body, the source's own segment lengths (SMPL frame)."""
    if K is None:
        K = derive_corrections(mapping, skeleton)
    units = _units(mapping, skeleton)
    P = np.array([mapping.axes @ skeleton.rest_point(mapping.joints[n].pos) for n in JOINT_NAMES])
    off = np.zeros((N_JOINTS, 3))
    for j in range(1, N_JOINTS):
        p = PARENTS[j]
        off[j] = rot.rotate(rot.conj(K[p]), P[j] - P[p]) * units
    return off


def apply_mapping(
    source: SourceMotion,
    mapping: Mapping,
    *,
    name: str = "",
    source_desc: str = "",
    licence: str = "",
    check: bool = True,
) -> Motion:
    """A source motion on our body: parent-relative exp-maps, root in m, the source's own offsets.

    source: the reader's motion; mapping: see the module docstring. Returns a
    :class:`~imocap.core.body.motion.Motion` at the source's rate, SMPL frame. ``joint_rotvec`` is
    continuous in time (:func:`~imocap.core.mocap.continuity.continuous_rotvec`).
    """
    sk = source.skeleton
    K = derive_corrections(mapping, sk, check=check)
    units = _units(mapping, sk)
    qR = _proper(mapping.axes)
    rot_idx = [sk.index(mapping.rot_source(j)) for j in range(N_JOINTS)]
    W = source.q_world_from_joint[:, rot_idx]  # [T, 24, 4] source axes
    W = rot.mul(rot.mul(qR, W), rot.conj(qR))
    Q = rot.normalize(rot.mul(W, K))  # q_smpl_from_joint
    local = np.empty_like(Q)
    local[:, 0] = Q[:, 0]
    parents = np.array(PARENTS[1:])
    local[:, 1:] = rot.mul(rot.conj(Q[:, parents]), Q[:, 1:])
    pelvis = source.point_positions([mapping.joints["pelvis"].pos])[:, 0]
    root_pos = np.einsum("ij,tj->ti", mapping.axes, pelvis) * units
    return Motion(
        name=name,
        rate_hz=source.rate_hz,
        joint_rotvec=continuous_rotvec(local),
        root_pos=root_pos,
        offsets=mapped_offsets(mapping, sk, K),
        source=source_desc,
        licence=licence,
        meta={"mapping": mapping.name},
    )


def source_points_m(source: SourceMotion, mapping: Mapping) -> np.ndarray:
    """[T, 24, 3] m: world positions (SMPL axes) of the source points each SMPL joint sits at."""
    pts = source.point_positions([mapping.joints[n].pos for n in JOINT_NAMES])
    return np.einsum("ij,tkj->tki", mapping.axes, pts) * _units(mapping, source.skeleton)


def position_residual(source: SourceMotion, motion: Motion, mapping: Mapping) -> np.ndarray:
    """[T, 24] m: distance between our forward kinematics of ``motion`` and the source points it maps.

    ~0 (rounding) for a mapping whose ``pos`` paths are rigid with their parent's ``rot``.
    """
    from imocap.core.body.kinematics import motion_kinematics

    _, pos = motion_kinematics(motion)
    return np.linalg.norm(pos - source_points_m(source, mapping), axis=-1)


def write_corrections(path: str | Path, doc: dict, mapping: Mapping, K: np.ndarray) -> dict[str, list[float]]:
    """Store the rest corrections ``K`` [24, 4] of the joints that have an ``aim`` in the mapping file's
    document ``doc`` (of ``mapping``) and rewrite the file ``path`` (one line per joint).

    Returns the stored corrections by SMPL joint name. Deriving them from the reference skeleton is
    :func:`imocap.core.mocap.load.derive_file` (``python -m imocap.core.mocap derive``).
    """
    out = {}
    for j, n in enumerate(JOINT_NAMES):
        if mapping.joints[n].aim is not None:
            q = [round(float(x), 6) for x in rot.canonical(K[j])]
            doc["joints"][n]["rest_correction"] = q
            out[n] = q
    Path(path).write_text(_dump(doc))
    return out


def _dump(doc: dict) -> str:
    """JSON with one line per joint entry (readable diffs)."""
    head = {k: v for k, v in doc.items() if k != "joints"}
    lines = ["{"]
    for k, v in head.items():
        lines.append(f"  {json.dumps(k)}: {json.dumps(v)},")
    lines.append('  "joints": {')
    items = list(doc["joints"].items())
    for i, (k, v) in enumerate(items):
        lines.append(f"    {json.dumps(k)}: {json.dumps(v)}{',' if i < len(items) - 1 else ''}")
    lines.append("  }")
    lines.append("}")
    return "\n".join(lines) + "\n"
