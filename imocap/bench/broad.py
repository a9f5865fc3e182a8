"""BROAD trials (Laidig et al. 2021, CC BY 4.0): loading and the groups reported in docs/benchmarks.md.

The trials live in ``<data>/broad/*.npz`` (``$IMOCAP_DATA`` or ``../shared/data``; see its README).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from imocap.core.mocap.datasets import data_dir

#: Report groups: BROAD's trial group → the group we report (issue 4).
REPORT_GROUP = {
    "undisturbed_rotation": "undisturbed",
    "undisturbed_translation": "undisturbed",
    "undisturbed_combined": "undisturbed",
    "tapping": "tapping",
    "vibration": "vibration",
    "stationary_magnet": "magnet",
    "attached_magnet": "magnet",
    "office_environment": "office",
    "mixed": "mixed",
}
GROUP_ORDER = ("undisturbed", "tapping", "vibration", "magnet", "office", "mixed")


@dataclass
class Trial:
    name: str
    group: str  # BROAD's group
    report_group: str
    rate_hz: float
    gyr: np.ndarray  # [T, 3] rad/s
    acc: np.ndarray  # [T, 3] m/s²
    mag: np.ndarray  # [T, 3] µT
    quat_gt: np.ndarray  # [T, 4] q_ENU_from_IMU, NaN where tracking was lost
    movement: np.ndarray  # [T] bool


def broad_dir() -> Path:
    return data_dir() / "broad"


def load_trials(directory: Path | None = None, only: list[str] | None = None) -> list[Trial]:
    """All trials in ``directory`` (default: the shared BROAD folder), sorted by name.

    only: keep trials whose name starts with one of these prefixes (e.g. ``["02", "32"]``).
    Raises FileNotFoundError saying where it looked when there are none.
    """
    directory = Path(directory) if directory is not None else broad_dir()
    files = sorted(directory.glob("*.npz"))
    if only:
        files = [f for f in files if any(f.stem.startswith(o) for o in only)]
    if not files:
        raise FileNotFoundError(f"no BROAD trials (*.npz) in {directory}; set IMOCAP_DATA to the shared data folder")
    trials = []
    for f in files:
        with np.load(f) as d:
            group = str(d["group"])
            trials.append(
                Trial(
                    name=str(d["name"]),
                    group=group,
                    report_group=REPORT_GROUP.get(group, group),
                    rate_hz=float(d["rate_hz"]),
                    gyr=d["gyr"].astype(np.float64),
                    acc=d["acc"].astype(np.float64),
                    mag=d["mag"].astype(np.float64),
                    quat_gt=d["quat_gt"].astype(np.float64),
                    movement=d["movement"].astype(bool),
                )
            )
    return trials
