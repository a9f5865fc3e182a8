"""Every motion clip of the shared mocap data, with its split, from ``mocap/MANIFEST.tsv``.

``catalog()`` lists the clips (ASF skeleton files are not clips); ``split_minutes()`` sums the
minutes of motion per split. Minutes here count *motion* frames: the dance files' added T-pose
frame is excluded (the README's and MANIFEST's minutes include it), at each file's true rate
(salsa 60 Hz). ``python -m imocap.core.mocap catalog`` prints the table of docs/data.md;
``--verify`` also loads every clip and checks its frame count against the MANIFEST.
"""

from __future__ import annotations

import csv
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

from imocap.core.mocap.datasets import DATASETS, SPLITS, mocap_dir, rate_of, split_of, subject_of


@dataclass(frozen=True)
class Clip:
    """One motion file. rel: path below ``mocap/``; dataset: top folder; subject: CMU subject,
    dance style or HDM05 actor; frames: frames in the file (MANIFEST); motion_frames: without the
    added T-pose frame; rate_hz: true rate; split: train/val/test; source: MANIFEST source column;
    licence: the data set's licence string."""

    rel: str
    dataset: str
    subject: str
    frames: int
    motion_frames: int
    rate_hz: float
    split: str
    source: str
    licence: str

    @property
    def minutes(self) -> float:
        """Minutes of motion (motion_frames / rate_hz / 60)."""
        return self.motion_frames / self.rate_hz / 60.0

    def path(self, root: str | Path | None = None) -> Path:
        """Absolute path of the file (``root``: the mocap folder; default the shared data's)."""
        return (Path(root) if root is not None else mocap_dir()) / self.rel


def catalog(root: str | Path | None = None, split: str | None = None) -> list[Clip]:
    """Clips listed in ``<root>/MANIFEST.tsv`` (root: the mocap folder; default ``<data dir>/mocap``).

    split: keep only ``"train"``, ``"val"`` or ``"test"``. Sorted by path. Raises
    FileNotFoundError (saying where it looked) when the data are absent.
    """
    root = Path(root) if root is not None else mocap_dir()
    manifest = root / "MANIFEST.tsv"
    if not manifest.exists():
        raise FileNotFoundError(f"{manifest} not found: set IMOCAP_DATA to the shared data folder (holding mocap/)")
    if split is not None and split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
    clips = []
    with manifest.open(newline="") as f:
        for row in csv.DictReader(f, delimiter="\t"):
            rel = row["path"]
            frames = int(row["frames"])
            if frames == 0 or ".asf" in rel:
                continue
            ds = DATASETS[rel.split("/", 1)[0]]
            rate = rate_of(rel)
            manifest_rate = float(row["rate_hz"])
            if abs(manifest_rate - rate) > 1e-6:
                raise ValueError(f"{manifest}: {rel} has rate {manifest_rate} Hz, the data set rules say {rate} Hz")
            clips.append(
                Clip(
                    rel=rel,
                    dataset=ds.folder,
                    subject=subject_of(rel),
                    frames=frames,
                    motion_frames=frames - ds.added_frames,
                    rate_hz=rate,
                    split=split_of(rel),
                    source=row["source"],
                    licence=ds.licence,
                )
            )
    clips.sort(key=lambda c: c.rel)
    return [c for c in clips if split is None or c.split == split]


def split_minutes(clips: list[Clip]) -> dict[str, float]:
    """Minutes of motion per split (train, val, test)."""
    out = dict.fromkeys(SPLITS, 0.0)
    for c in clips:
        out[c.split] += c.minutes
    return out


def summary_rows(clips: list[Clip]) -> list[tuple[str, str, str, int, float]]:
    """(split, dataset, subject, clips, minutes) per subject folder, sorted by split then folder."""
    acc: dict[tuple[str, str, str], list[float]] = defaultdict(lambda: [0, 0.0])
    for c in clips:
        a = acc[(c.split, c.dataset, c.subject)]
        a[0] += 1
        a[1] += c.minutes
    order = {s: i for i, s in enumerate(SPLITS)}
    return [
        (s, d, sub, int(n), m) for (s, d, sub), (n, m) in sorted(acc.items(), key=lambda kv: (order[kv[0][0]], kv[0]))
    ]


def verify(clips: list[Clip], root: str | Path | None = None) -> list[str]:
    """Load every clip at its own rate; return a message per clip whose frame count differs from the MANIFEST."""
    from imocap.core.mocap.load import load_motion

    problems = []
    for c in clips:
        m = load_motion(c.path(root), rate_hz=None)
        if m.n_frames != c.motion_frames:
            problems.append(f"{c.rel}: {m.n_frames} motion frames loaded, MANIFEST says {c.motion_frames}")
    return problems
