"""The numbers of a calibration report (thesis Fig. 3.10, 3.12, 3.21–3.23, Table 3.3): norms before and after.

For the board recording the calibration was made from: per triad, the norm dispersion across the board's
sensors (Table 3.3's MAD) at rest and in motion, raw and calibrated; per sensor the mean norm at rest; the
uncertainty at rest and in motion. The PNG beside it is drawn by :mod:`imocap.viz.calibration_report`.
"""

from __future__ import annotations

import numpy as np

from imocap.core.calibration.evaluation import calibrated_outputs, norm_mad
from imocap.core.calibration.result import CalibrationResult
from imocap.core.calibration.segmentation import Segmentation
from imocap.core.calibration.triad import TRIADS
from imocap.core.calibration.uncertainty import dynamic_mask, rest_mask
from imocap.core.recording import Recording

UNITS = {"acc": "m/s^2", "gyr": "rad/s", "mag": "uT"}


def report_numbers(result: CalibrationResult, rec: Recording, seg: Segmentation) -> dict:
    """A JSON-able summary (see the module docstring)."""
    raw = {t: getattr(rec, t) for t in TRIADS}
    cal = calibrated_outputs(result.sensors, rec)
    static, dynamic = rest_mask(seg, rec.n_samples), dynamic_mask(seg, rec.n_samples)
    out = {"method": result.method, "segments": seg.counts(), "units": UNITS, "norm_mad": {}, "rest_norm": {}}
    for phase, mask in (("static", static), ("dynamic", dynamic)):
        out["norm_mad"][phase] = {"raw": norm_mad(raw, mask), "calibrated": norm_mad(cal, mask)}
    for t in TRIADS:
        out["rest_norm"][t] = {
            name: {
                "raw": float(np.nanmean(np.linalg.norm(raw[t][static, s], axis=-1))),
                "calibrated": float(np.nanmean(np.linalg.norm(cal[t][static, s], axis=-1))),
            }
            for s, name in enumerate(rec.sensors)
        }
    out["uncertainty"] = result.uncertainty
    return out
