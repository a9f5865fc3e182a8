"""``load_motion``: any supported mocap file onto our body, at our rate, with its provenance.

Readers by extension (``.xz`` is decompressed transparently): ``.amc`` (needs its ``.asf``: the
actor's ASF in the same folder, ``01_01.amc`` → ``01.asf``, ``HDM_bd_….amc`` → ``HDM_bd.asf``)
and ``.bvh``. The mapping onto the SMPL body is picked from the shipped mapping files by the
skeleton's joint names, or named / given as a path. For files of the shared data set
(:mod:`imocap.core.mocap.datasets`) the frame rate override (salsa is 60 Hz) and the dance set's
added T-pose frame are applied and the licence and source strings are attached.
"""

from __future__ import annotations

import json
from pathlib import Path

from imocap.core.body.motion import Motion
from imocap.core.mocap import amc as amc_mod
from imocap.core.mocap.asf import read_asf
from imocap.core.mocap.bvh import read_bvh
from imocap.core.mocap.datasets import data_dir as default_data_dir
from imocap.core.mocap.datasets import dataset_of, rate_of, relative_path, split_of, subject_of
from imocap.core.mocap.mapping import (
    Mapping,
    MappingError,
    apply_mapping,
    derive_corrections,
    find_mapping,
    load_mapping,
    parse_mapping,
    write_corrections,
)
from imocap.core.mocap.resample import ResampleParams, resample_motion
from imocap.core.mocap.retarget import retarget
from imocap.core.mocap.source import SourceMotion, SourceSkeleton
from imocap.core.mocap.textfile import format_suffix, stem

SUPPORTED = (".amc", ".bvh", ".asf")


def find_asf(amc_path: str | Path) -> Path:
    """The ASF skeleton of an AMC file: the only ``.asf(.xz)`` beside it, or the one whose name
    starts the AMC's (``01.asf`` for ``01_01.amc``, ``HDM_bd.asf`` for ``HDM_bd_kick_001_120.amc``)."""
    amc_path = Path(amc_path)
    folder = amc_path.parent
    cands = sorted(p for p in folder.iterdir() if format_suffix(p) == ".asf")
    if len(cands) == 1:
        return cands[0]
    s = stem(amc_path)
    matching = [p for p in cands if s.startswith(stem(p) + "_")]
    if matching:
        return max(matching, key=lambda p: len(stem(p)))
    raise FileNotFoundError(
        f"{amc_path}: no ASF skeleton found beside it (looked for *.asf / *.asf.xz in {folder}); pass asf=<path>"
    )


def read_skeleton(path: str | Path) -> SourceSkeleton:
    """The source skeleton of an ``.asf``, ``.amc`` (its ASF) or ``.bvh`` file."""
    suf = format_suffix(path)
    if suf == ".asf":
        return read_asf(path).source_skeleton()
    if suf == ".amc":
        return read_asf(find_asf(path)).source_skeleton()
    if suf == ".bvh":
        return read_bvh(path).source_skeleton()
    raise ValueError(f"{path}: unsupported file type {suf!r} (supported: {', '.join(SUPPORTED)})")


def read_source(path: str | Path, *, asf: str | Path | None = None, rate_hz: float | None = None) -> SourceMotion:
    """The file's motion on its own skeleton (all frames, header or given rate; no dataset rules)."""
    suf = format_suffix(path)
    if suf == ".amc":
        skel = read_asf(asf if asf is not None else find_asf(path))
        return amc_mod.source_motion(skel, amc_mod.read_amc(path, skel), rate_hz or amc_mod.AMC_RATE_HZ)
    if suf == ".bvh":
        return read_bvh(path).source_motion(rate_hz)
    raise ValueError(f"{path}: no motion in a {suf!r} file (motion files: .amc with its .asf, .bvh)")


def load_motion(
    path: str | Path,
    *,
    rate_hz: float | None = 60.0,
    height_m: float | None = None,
    mapping: str | Path | Mapping | None = None,
    asf: str | Path | None = None,
    source_rate_hz: float | None = None,
    skip_frames: int | None = None,
    resample: ResampleParams = ResampleParams(),
) -> Motion:
    """A mocap file as a :class:`~imocap.core.body.motion.Motion` on our body (SMPL frame, m, rad).

    path: ``.amc``/``.bvh`` (optionally ``.xz``); rate_hz: output rate (Hz; anti-aliased
    resampling, see :mod:`~imocap.core.mocap.resample`), None keeps the source rate; height_m:
    retarget to our segment lengths for this stature (m), None keeps the source's own segment
    lengths (then our forward kinematics reproduces the file's joint positions); mapping: shipped
    mapping name, JSON path or Mapping (None: picked by joint names); asf: skeleton of an AMC (None:
    found beside it); source_rate_hz: the file's true rate (None: the data set's, e.g. 60 Hz for
    salsa, else the header's / 120 Hz for AMC); skip_frames: leading frames that are not motion
    (None: the data set's, 1 for the dance T-pose, else 0).

    ``meta`` holds path (below mocap/ for data-set files), dataset, subject, split, mapping,
    source_rate_hz, skipped_frames.
    """
    path = Path(path)
    rel = relative_path(path)
    ds = dataset_of(rel) if rel else None
    if source_rate_hz is None and ds is not None:
        source_rate_hz = rate_of(rel)
    if skip_frames is None:
        skip_frames = ds.added_frames if ds is not None else 0
    src = read_source(path, asf=asf, rate_hz=source_rate_hz)
    if skip_frames:
        if src.n_frames <= skip_frames:
            raise ValueError(f"{path}: {src.n_frames} frames, nothing left after skipping {skip_frames}")
        src = src.slice(skip_frames, src.n_frames)
    if mapping is None:
        m = find_mapping(src.skeleton)
    elif isinstance(mapping, Mapping):
        m = mapping
    else:
        m = load_mapping(mapping)
    if ds is not None:
        source_desc = f"{ds.title}: {rel}"
        licence = ds.licence
        name = rel.rsplit(".", 2 if rel.endswith(".xz") else 1)[0]
    else:
        source_desc, licence, name = str(path), "unknown: check the licence of the source file", stem(path)
    motion = apply_mapping(src, m, name=name, source_desc=source_desc, licence=licence)
    motion.meta.update(
        path=rel or str(path),
        dataset=ds.folder if ds else "",
        subject=subject_of(rel) if rel else "",
        split=split_of(rel) if rel else "",
        source_rate_hz=src.rate_hz,
        skipped_frames=int(skip_frames),
    )
    if rate_hz is not None:
        motion = resample_motion(motion, rate_hz, resample)
    if height_m is not None:
        motion = retarget(motion, height_m=height_m)
    return motion


def derive_file(path: str | Path, data_dir: str | Path | None = None) -> dict[str, list[float]]:
    """Re-derive the stored corrections of a mapping file from its reference skeleton; rewrite the file.

    Returns the new corrections by SMPL joint name. Used by ``python -m imocap.core.mocap
    derive <mapping.json>``; needs the shared data.
    """
    path = Path(path)
    doc = json.loads(path.read_text())
    m = parse_mapping(doc, str(path))
    if not m.reference_skeleton:
        raise MappingError(f"{path}: no reference_skeleton to derive corrections from")
    root = Path(data_dir) if data_dir is not None else default_data_dir()
    sk = read_skeleton(root / m.reference_skeleton)
    return write_corrections(path, doc, m, derive_corrections(m, sk, check=False))
