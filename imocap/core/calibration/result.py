"""A calibration estimated from a board recording, and its file (the calibration format, version 1, extended).

The file is the one ingest and fusion read (:mod:`.triad`): ``"version": 1`` and per sensor and triad ``S``,
``b`` and ``sigma`` (here: the 1-σ at rest). Added, and ignored by readers that do not know them: per triad
``sigma_dynamic`` [3] (1-σ in motion), ``S_std`` [3, 3] and ``b_std`` [3] (the spread of the weak learners),
and at the top ``"provenance"``: method, protocol steps found, recording, time (UTC, ISO 8601), software
version, seed, learners.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from imocap.core.calibration.triad import TRIADS, SensorCalibration, TriadCalibration


@dataclass
class CalibrationResult:
    """What a calibration method returns.

    method: its name ('weak', 'baseline', 'two-tier', …); sensors: {name: SensorCalibration} (S, b per triad);
    uncertainty: {name: {triad: {"sigma_static": [3], "sigma_dynamic": [3], …}}} in triad units (any extra
    keys are written too); provenance: free-form JSON (the CLI adds time, version, recording, steps).
    """

    method: str
    sensors: dict[str, SensorCalibration]
    uncertainty: dict[str, dict[str, dict]] = field(default_factory=dict)
    provenance: dict = field(default_factory=dict)

    def with_sigma(self) -> dict[str, SensorCalibration]:
        """The calibrations with each triad's ``sigma`` set to its sigma_static (where known)."""
        out = {}
        for name, cal in self.sensors.items():
            unc = self.uncertainty.get(name, {})
            out[name] = SensorCalibration(
                **{
                    t: TriadCalibration(getattr(cal, t).S, getattr(cal, t).b, unc.get(t, {}).get("sigma_static"))
                    for t in TRIADS
                }
            )
        return out


def result_to_json(result: CalibrationResult) -> dict:
    """The calibration file's document (see the module docstring)."""
    sensors = {}
    for name, cal in result.with_sigma().items():
        sensors[name] = {}
        for t in TRIADS:
            d = getattr(cal, t).to_json()
            extra = {k: v for k, v in result.uncertainty.get(name, {}).get(t, {}).items() if k != "sigma_static"}
            sensors[name][t] = {**d, **{k: np.asarray(v).tolist() for k, v in extra.items()}}
    return {"version": 1, "sensors": sensors, "provenance": {"method": result.method, **result.provenance}}


def save_result(path: str | Path, result: CalibrationResult) -> Path:
    """Write the extended calibration file; ``load_calibration`` reads it back (S, b, sigma)."""
    path = Path(path)
    path.write_text(json.dumps(result_to_json(result), indent=2))
    return path
