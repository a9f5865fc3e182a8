"""How good is a calibration? Errors against the simulator's truth, and the board's norm dispersion (Table 3.2, 3.3).

Outputs are compared in the gauge of this package (:mod:`.gauge`): the true signals rotated by each sensor's
Q (the rotation that makes its true accelerometer S upper triangular). A method that fixes its frame another
way (the ellipsoid fit's symmetric S, the level rotation's nominal axes) carries that rotation in its 3-axis
errors; norm errors do not depend on the frame.
"""

from __future__ import annotations

import numpy as np

from imocap.core.calibration.gauge import acc_gauge_rotation, to_acc_gauge
from imocap.core.calibration.triad import TRIADS, SensorCalibration
from imocap.core.recording import Recording


def calibrated_outputs(sensors: dict[str, SensorCalibration], rec: Recording) -> dict[str, np.ndarray]:
    """{triad: [T, N, 3]} x = S⁻¹(y − b) of every sensor of rec (m/s², rad/s, µT)."""
    out = {}
    for t in TRIADS:
        y = getattr(rec, t)
        out[t] = np.stack([getattr(sensors[name], t).apply(y[:, s]) for s, name in enumerate(rec.sensors)], axis=1)
    return out


def true_signals_in_gauge(rec: Recording) -> dict[str, np.ndarray]:
    """{triad: [T, N, 3]} the simulator's error-free signals (truth_*_ideal) rotated into the gauge frame."""
    Q = np.array([acc_gauge_rotation(S) for S in rec.extras["truth_S_acc"]])  # [N, 3, 3]
    return {t: np.einsum("nij,tnj->tni", Q, rec.extras[f"truth_{t}_ideal"]) for t in TRIADS}


def output_errors(
    sensors: dict[str, SensorCalibration], rec: Recording, mask: np.ndarray | None = None
) -> dict[str, dict[str, float]]:
    """{triad: {"mae_axis", "mae_norm", "rms_axis"}} of calibrated vs true signals over the samples in mask [T]
    (default all), every sensor and axis; triad units."""
    cal, true = calibrated_outputs(sensors, rec), true_signals_in_gauge(rec)
    mask = np.ones(rec.n_samples, dtype=bool) if mask is None else mask
    out = {}
    for t in TRIADS:
        e = (cal[t] - true[t])[mask]
        e_norm = (np.linalg.norm(cal[t], axis=-1) - np.linalg.norm(true[t], axis=-1))[mask]
        out[t] = {
            "mae_axis": float(np.nanmean(np.abs(e))),
            "rms_axis": float(np.sqrt(np.nanmean(e**2))),
            "mae_norm": float(np.nanmean(np.abs(e_norm))),
        }
    return out


def parameter_errors(
    sensors: dict[str, SensorCalibration], truth: dict[str, SensorCalibration]
) -> dict[str, dict[str, float]]:
    """{triad: {"S_max", "S_rms", "b_max", "b_rms"}}: |estimate − truth| of S (dimensionless) and b (triad
    unit) over all sensors, the truth in the gauge frame."""
    out = {}
    for t in TRIADS:
        dS = np.array([getattr(sensors[n], t).S - getattr(to_acc_gauge(truth[n]), t).S for n in truth])
        db = np.array([getattr(sensors[n], t).b - getattr(truth[n], t).b for n in truth])
        out[t] = {
            "S_max": float(np.abs(dS).max()),
            "S_rms": float(np.sqrt(np.mean(dS**2))),
            "b_max": float(np.abs(db).max()),
            "b_rms": float(np.sqrt(np.mean(db**2))),
        }
    return out


def norm_mad(outputs: dict[str, np.ndarray], mask: np.ndarray) -> dict[str, float]:
    """{triad: MAD}: the mean over samples in mask [T] of the mean absolute deviation of the N sensors' norms
    from their board mean (Table 3.3; triad units). outputs: {triad: [T, N, 3]} (raw or calibrated)."""
    out = {}
    for t, x in outputs.items():
        norm = np.linalg.norm(x[mask], axis=-1)
        out[t] = float(np.nanmean(np.abs(norm - np.nanmean(norm, axis=1, keepdims=True))))
    return out
