"""Accepted calibrations on disk, one JSON file per subject, so that a restarted service keeps them.

``<state_dir>/<site>__<person>.json`` holds :meth:`AnatomyCalibration.to_json`. Writes go to a temporary
file that is renamed over the old one, so a crash or a full disk never leaves half a file; a file that
cannot be read back (garbled, another body) is moved aside to ``*.bad`` and reported, never used.
"""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path

from imocap.core.anatomy.calibration import AnatomyCalibration

log = logging.getLogger("imocap.anatomy")


class CalibrationStore:
    def __init__(self, folder: Path | None) -> None:
        self.folder = folder

    def path(self, subject: str) -> Path | None:
        return None if self.folder is None else self.folder / f"{subject.replace('/', '__')}.json"

    def save(self, subject: str, cal: AnatomyCalibration) -> str | None:
        """Write the calibration; returns None, or the reason it could not be kept (disk full, read-only)."""
        p = self.path(subject)
        if p is None:
            return None
        tmp = p.with_suffix(f".tmp{os.getpid()}")
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
            tmp.write_text(json.dumps(cal.to_json(), indent=1))
            os.replace(tmp, p)
            return None
        except OSError as e:
            tmp.unlink(missing_ok=True)
            return (
                f"the calibration of {subject} could not be saved to {p} ({e.strerror}); "
                "it is used, but a restart loses it"
            )

    def load(self, subject: str, sensors: tuple[str, ...]) -> tuple[AnatomyCalibration | None, str | None]:
        """(calibration or None, a sentence when a stored file was refused)."""
        p = self.path(subject)
        if p is None or not p.exists():
            return None, None
        try:
            cal = AnatomyCalibration.from_json(json.loads(p.read_text()))
            if tuple(cal.sensors) != tuple(sensors):
                raise ValueError(f"it is for the sensors {', '.join(cal.sensors)}, not {', '.join(sensors)}")
            return cal, None
        except (OSError, ValueError, KeyError, TypeError) as e:
            bad = p.with_suffix(".bad")
            try:
                os.replace(p, bad)
            except OSError:
                bad = p
            return None, f"the stored calibration of {subject} ({bad}) was not used: {e}; calibrate again"
