"""Single-sensor field calibrations the thesis compares with (Table 3.2), on the same experiments.

- Gyroscope, level rotation (Wu & Wang 2018): the board's level turns (protocol #1) with the sensor's axes
  taken as the nominal ones — each turn set's axis is the package axis ±e_j nearest to its integrated rate —
  and S_g from v_i = S_g (Θ_i e_i) by least squares; b_g the mean raw rate at all rests. Mounting and table
  tilt go into S_g: the method assumes the axes are aligned with the turntable.
- Accelerometer, multi-position (Särkkä et al. 2017, 20 positions of the icosahedron): the ellipsoid
  (y − b)ᵀ P (y − b) = g² fitted to the mean readings at the rests by linear least squares (9 unknowns),
  S the upper-triangular factor of P (the gauge of this package).
- Magnetometer, ellipsoid fit (the thesis's figure-of-eight baseline on a sphere): the same fit to every
  sample of the positions recording with the field intensity as the norm, S⁻¹ the symmetric square root of P.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import sqrtm

from imocap.core.calibration import weak_gyro
from imocap.core.calibration.gauge import upper_from_norm_form
from imocap.core.calibration.methods import MethodOptions
from imocap.core.calibration.result import CalibrationResult
from imocap.core.calibration.segmentation import Segmentation, segment
from imocap.core.calibration.triad import SensorCalibration, TriadCalibration
from imocap.core.calibration.weak_ensemble import GRAVITY, rest_means, turn_span
from imocap.core.calibration.weak_mag import field_norm_after_hard_iron, hard_iron_minmax
from imocap.core.recording import Recording


def ellipsoid_fit(y: np.ndarray, norm: float) -> tuple[np.ndarray, np.ndarray]:
    """P [3, 3], b [3] with (y − b)ᵀ P (y − b) = norm² for readings y [L ≥ 9, 3] (linear least squares, 9 unknowns)."""
    y = y[np.all(np.isfinite(y), axis=-1)]
    if y.shape[0] < 9:
        raise ValueError(f"ellipsoid fit: needs at least 9 readings, got {y.shape[0]}")
    x0, x1, x2 = y.T
    # yᵀPy + qᵀy = 1 (a quadric around a centre near 0 never passes through 0): 9 unknowns, no scale freedom.
    A = np.stack([x0**2, x1**2, x2**2, 2 * x0 * x1, 2 * x0 * x2, 2 * x1 * x2, x0, x1, x2], axis=1)
    p, *_ = np.linalg.lstsq(A, np.ones(y.shape[0]), rcond=None)
    P = np.array([[p[0], p[3], p[4]], [p[3], p[1], p[5]], [p[4], p[5], p[2]]])
    b = -0.5 * np.linalg.solve(P, p[6:9])
    level = 1.0 + b @ P @ b  # (y − b)ᵀ P (y − b) = level
    return P * norm**2 / level, b


def level_rotation_gyro(rec: Recording, seg: Segmentation) -> tuple[np.ndarray, np.ndarray]:
    """S [N, 3, 3], b [N, 3] of every gyro by the level-rotation method (see the module docstring)."""
    dt = 1.0 / rec.rate_hz
    bias = rest_means(rec.gyr, seg.of_kind("rest")).mean(axis=0)  # [N, 3]
    turns = seg.of_kind("turns")
    v = np.array([weak_gyro.turn_integral(rec.gyr, bias, dt, *turn_span(seg, t)) for t in turns])  # [K, N, 3]
    k = np.array([len(t.turn_ends) for t in turns])
    S = np.empty((v.shape[1], 3, 3))
    for s in range(v.shape[1]):
        j = np.argmax(np.abs(v[:, s]), axis=1)
        axes = np.eye(3)[j] * np.sign(v[np.arange(len(j)), s, j])[:, None]
        S[s] = weak_gyro.gyro_scale_from_turns(v[:, s], axes, 2 * np.pi * k)
    return S, bias


def multi_position_acc(rec: Recording, seg: Segmentation, gravity: float = GRAVITY) -> list[TriadCalibration]:
    """Every accelerometer by the 20-position ellipsoid fit of its rest means (see the module docstring)."""
    means = rest_means(rec.acc, seg.of_kind("rest"))  # [P, N, 3]
    out = []
    for s in range(means.shape[1]):
        P, b = ellipsoid_fit(means[:, s], gravity)
        out.append(TriadCalibration(S=upper_from_norm_form(P), b=b))
    return out


def ellipsoid_mag(rec: Recording, field_ut: float | None = None) -> tuple[list[TriadCalibration], float]:
    """Every magnetometer by the ellipsoid fit of all its samples; returns (calibrations, the field used, µT)."""
    if field_ut is None:
        field_ut = rec.meta.get("earth_field_ut") or float(
            np.median(
                [
                    field_norm_after_hard_iron(rec.mag[:, s], hard_iron_minmax(rec.mag[:, s]))
                    for s in range(rec.mag.shape[1])
                ]
            )
        )
    out = []
    for s in range(rec.mag.shape[1]):
        P, b = ellipsoid_fit(rec.mag[:, s], field_ut)
        out.append(TriadCalibration(S=np.linalg.inv(np.real(sqrtm(P))), b=b))
    return out, float(field_ut)


def calibrate_baseline(rec: Recording, seg: Segmentation, options: MethodOptions) -> CalibrationResult:
    """Level rotation (gyro, from rec's protocol #1), multi-position (acc) and ellipsoid (mag) from
    options.positions (the icosahedron; default: rec itself)."""
    positions = options.positions or rec
    pos_seg = seg if positions is rec else segment(positions.acc, positions.gyr, positions.mag, positions.rate_hz)
    S_g, b_g = level_rotation_gyro(rec, seg)
    acc = multi_position_acc(positions, pos_seg)
    mag, field = ellipsoid_mag(positions, options.field_ut)
    sensors = {
        name: SensorCalibration(acc=acc[s], gyr=TriadCalibration(S_g[s], b_g[s]), mag=mag[s])
        for s, name in enumerate(rec.sensors)
    }
    steps = {
        "gyr": "level rotation (Wu & Wang 2018)",
        "acc": "multi-position (Särkkä et al. 2017)",
        "mag": "ellipsoid fit",
    }
    return CalibrationResult("baseline", sensors, provenance={"baselines": steps, "field_ut": field})
