"""What each folder of the shared mocap data is: rates, added frames, licences, splits.

The facts come from ``../shared/data/README.md`` (authoritative): CMU folders are under the CMU
terms, ``hdm05/`` under CC BY-SA 3.0; the salsa files are 60 Hz although their header says 120;
the first frame of every dance file is a T-pose added by the conversion; HDM05 actors mm and tr are
the test set.

Split (deterministic, by subject, so no person is in two splits):

- test: HDM05 actors ``mm`` and ``tr`` (README: never train, tune or select on them);
- val: HDM05 actor ``dg`` (an unseen actor performing the test's 11 motion classes, so validation
  mirrors the test), CMU subject 13 (jumps, exercise sequences, jogging) and CMU subject 09 (run;
  walk forward, backward, sideways) — locomotion and exercise by people not in training;
- train: everything else (CMU 01, 02, 10, 14, 16, 05, 06, the dance set; HDM05 bd, bk).

Salsa files 01–15 and 16–30 are couples recorded together; all dance files are train, so the two
partners of a couple never straddle splits.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

CMU_ACKNOWLEDGEMENT = (
    "The data used in this project was obtained from mocap.cs.cmu.edu. "
    "The database was created with funding from NSF EIA-0196217."
)
CMU_LICENCE = (
    "CMU Graphics Lab Motion Capture Database terms: free for all uses; may be included in commercially-sold "
    "products but not resold directly, even in converted form. " + CMU_ACKNOWLEDGEMENT
)
HDM05_CITATION = (
    'M. Müller, T. Röder, M. Clausen, B. Eberhardt, B. Krüger, A. Weber: "Documentation Mocap Database HDM05", '
    "Technical Report CG-2007-2, Universität Bonn, June 2007."
)
HDM05_ACKNOWLEDGEMENT = "The data used in this project was obtained from HDM05."
HDM05_LICENCE = (
    "Creative Commons Attribution-ShareAlike 3.0 Unported (CC BY-SA 3.0); adapted material must carry the same "
    "licence. Cite: " + HDM05_CITATION + " " + HDM05_ACKNOWLEDGEMENT
)

TEST_SUBJECTS = {("hdm05", "mm"), ("hdm05", "tr")}
VAL_SUBJECTS = {("hdm05", "dg"), ("cmu_amc", "13"), ("cmu_bvh", "09")}
SPLITS = ("train", "val", "test")


@dataclass(frozen=True)
class Dataset:
    """One top-level folder of ``mocap/``.

    folder: its name; title: data set and origin; licence: licence and attribution string attached
    to every Motion loaded from it; rate_hz: frame rate of its files; rate_overrides: subfolder →
    rate that replaces the header's (salsa); added_frames: frames at the start of each file that are
    not motion (the dance set's T-pose), dropped on load.
    """

    folder: str
    title: str
    licence: str
    rate_hz: float = 120.0
    rate_overrides: tuple[tuple[str, float], ...] = ()
    added_frames: int = 0


DATASETS: dict[str, Dataset] = {
    "cmu_amc": Dataset("cmu_amc", "CMU Graphics Lab Motion Capture Database (ASF/AMC)", CMU_LICENCE),
    "cmu_bvh": Dataset(
        "cmu_bvh", "CMU Graphics Lab Motion Capture Database (31-joint BVH converted from ASF/AMC)", CMU_LICENCE
    ),
    "cmu_dance_bvh": Dataset(
        "cmu_dance_bvh",
        "CMU Graphics Lab Motion Capture Database, Daz-friendly BVH conversion by Bruce Hahne (cgspeed.com)",
        CMU_LICENCE,
        rate_overrides=(("salsa", 60.0),),
        added_frames=1,
    ),
    "hdm05": Dataset(
        "hdm05", "HDM05 motion capture database (Universität Bonn / HdM Stuttgart), cut clips", HDM05_LICENCE
    ),
}


def data_dir() -> Path:
    """The shared data directory: ``$IMOCAP_DATA`` if set, else ``<repo>/../shared/data``."""
    env = os.environ.get("IMOCAP_DATA")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[3].parent / "shared" / "data"


def mocap_dir() -> Path:
    """``<data dir>/mocap``."""
    return data_dir() / "mocap"


def relative_path(path: str | Path) -> str | None:
    """Path below ``mocap/`` (``hdm05/bd/…amc.xz``) if ``path`` lies in a known data set folder, else None.

    The data set folder is recognised by name (``cmu_amc``, ``cmu_bvh``, ``cmu_dance_bvh``,
    ``hdm05``), preferably right below a folder named ``mocap``.
    """
    parts = Path(path).parts
    hits = [k for k in range(len(parts) - 1) if parts[k] in DATASETS]
    if not hits:
        return None
    below_mocap = [k for k in hits if k > 0 and parts[k - 1] == "mocap"]
    k = (below_mocap or hits)[-1]
    return "/".join(parts[k:])


def dataset_of(rel: str) -> Dataset | None:
    """The Dataset of a path below ``mocap/`` (None if unknown)."""
    return DATASETS.get(rel.split("/", 1)[0])


def subject_of(rel: str) -> str:
    """CMU subject, dance style or HDM05 actor: the folder below the data set folder."""
    parts = rel.split("/")
    return parts[1] if len(parts) > 2 else ""


def split_of(rel: str) -> str:
    """``"train"``, ``"val"`` or ``"test"`` for a path below ``mocap/`` (rule in the module docstring)."""
    key = (rel.split("/", 1)[0], subject_of(rel))
    if key in TEST_SUBJECTS:
        return "test"
    if key in VAL_SUBJECTS:
        return "val"
    return "train"


def rate_of(rel: str) -> float:
    """Frame rate (Hz) of a file below ``mocap/``, with the salsa override."""
    ds = dataset_of(rel)
    if ds is None:
        raise ValueError(f"{rel}: not in a known data set folder ({', '.join(DATASETS)})")
    sub = subject_of(rel)
    return dict(ds.rate_overrides).get(sub, ds.rate_hz)
