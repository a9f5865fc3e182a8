"""Offline runner: apply the calibration (eq. 4.1–4.3) and run a filter over whole recordings.

``run_filter`` takes signals [T, S, 3] (or [T, 3] for one sensor) and returns, per sample and
sensor, ``q_world_from_sensor`` (ENU), the world-frame orientation error covariance ``cov`` (rad²),
the gyro bias estimate and the flag bitmask (flags.py). The work is done in chunks so that a
caller can show progress; the filter state carries across chunks, so chunking does not change
the result.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from imocap.core.calibration.triad import SensorCalibration, load_calibration
from imocap.core.fusion.ekf2 import run_block
from imocap.core.fusion.madgwick import madgwick
from imocap.core.fusion.params import DEFAULT, Ekf1Params, Ekf2Params
from imocap.core.fusion.state import Ekf2State
from imocap.core.recording import Recording

FILTERS = ("ekf2", "ekf1", "madgwick")


@dataclass
class FusionResult:
    """Filter outputs. Shapes [T, S, ...], or [T, ...] when the input was one sensor's [T, 3]."""

    q_world_from_sensor: np.ndarray  # [T, S, 4] ENU, [w, x, y, z]
    cov: np.ndarray | None  # [T, S, 3, 3] rad², q_true = exp(δθ) ⊗ q_est with δθ ~ N(0, cov); None for madgwick
    gyro_bias: np.ndarray | None  # [T, S, 3] rad/s
    flags: np.ndarray  # [T, S] uint16 bitmask (imocap.core.fusion.flags.Flag)
    state: Ekf2State | None = None  # state after the last sample (EKF filters), to continue or save

    def arrays(self) -> dict[str, np.ndarray]:
        """The output arrays by name (for npz files); absent ones left out."""
        out = {"q_world_from_sensor": self.q_world_from_sensor, "flags": self.flags}
        if self.cov is not None:
            out["cov"] = self.cov
        if self.gyro_bias is not None:
            out["gyro_bias"] = self.gyro_bias
        return out


def apply_calibration(
    acc: np.ndarray,
    gyr: np.ndarray,
    mag: np.ndarray,
    sensors: list[str],
    calibration: dict[str, SensorCalibration] | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 4.1–4.3 per sensor: x = S⁻¹(y − b) for each triad; sensors without an entry are identity.

    acc, gyr, mag: [T, S, 3] raw SI readings; sensors: S names. Returns calibrated copies.
    """
    if not calibration:
        return acc, gyr, mag
    acc, gyr, mag = acc.copy(), gyr.copy(), mag.copy()
    for s, name in enumerate(sensors):
        cal = calibration.get(name)
        if cal is None:
            continue
        acc[:, s], gyr[:, s], mag[:, s] = cal.apply(acc[:, s], gyr[:, s], mag[:, s])
    return acc, gyr, mag


def run_filter(
    acc: np.ndarray,
    gyr: np.ndarray,
    mag: np.ndarray,
    rate_hz: float,
    *,
    t_ns: np.ndarray | None = None,
    filter: str = "ekf2",
    params: Ekf2Params | Ekf1Params | None = None,
    calibration: dict[str, SensorCalibration] | str | Path | None = None,
    sensors: list[str] | None = None,
    state: Ekf2State | None = None,
    chunk_size: int = 20000,
    progress: Callable[[int, int], None] | None = None,
) -> FusionResult:
    """Run ``filter`` ("ekf2", "ekf1" or "madgwick") over a recording from sample 0.

    acc m/s², gyr rad/s, mag µT: [T, S, 3] or [T, 3]; NaN marks an absent or broken sample.
    rate_hz: nominal rate; t_ns: [T] int64 hub time (None: exactly 1/rate apart).
    params: Ekf2Params for ekf2, Ekf1Params for ekf1, or None for the defaults.
    calibration: {sensor name: SensorCalibration}, or a calibration JSON path; sensors: names
    of the S sensors (default ``sensor0``…) used to look calibrations up.
    state: continue from this Ekf2State instead of the initial one (EKF filters).
    progress: called as progress(samples_done, samples_total) after each chunk.
    """
    if filter not in FILTERS:
        raise ValueError(f"fusion: unknown filter '{filter}' (choose one of {', '.join(FILTERS)})")
    acc, gyr, mag = (np.asarray(v, dtype=np.float64) for v in (acc, gyr, mag))
    single = gyr.ndim == 2
    if single:
        acc, gyr, mag = acc[:, None], gyr[:, None], mag[:, None]
    if not (acc.shape == gyr.shape == mag.shape and gyr.ndim == 3 and gyr.shape[2] == 3):
        raise ValueError(
            f"fusion: acc, gyr, mag must share a shape [T, S, 3] or [T, 3]; got {acc.shape}, {gyr.shape}, {mag.shape}"
        )
    T, S = gyr.shape[:2]
    sensors = list(sensors) if sensors is not None else [f"sensor{i}" for i in range(S)]
    if isinstance(calibration, (str, Path)):
        calibration = load_calibration(calibration)
    acc, gyr, mag = apply_calibration(acc, gyr, mag, sensors, calibration)

    if filter == "madgwick":
        beta = getattr(params, "beta", 0.1) if params is not None else 0.1
        q = np.stack([madgwick(gyr[:, s], acc[:, s], mag[:, s], rate_hz, beta) for s in range(S)], axis=1)
        if progress:
            progress(T, T)
        flags = np.zeros((T, S), dtype=np.uint16)
        return FusionResult(q[:, 0] if single else q, None, None, flags[:, 0] if single else flags)

    if filter == "ekf1":
        p = (params if isinstance(params, Ekf1Params) else Ekf1Params()).to_ekf2()
    else:
        p = params if isinstance(params, Ekf2Params) else DEFAULT
    st = state if state is not None else Ekf2State.initial(S, rate_hz, p)
    outs = []
    for a in range(0, max(T, 1), chunk_size):
        b = min(a + chunk_size, T)
        st, out = run_block(st, gyr[a:b], acc[a:b], mag[a:b], None if t_ns is None else t_ns[a:b], p)
        outs.append(out)
        if progress:
            progress(b, T)
    cat = {k: np.concatenate([o[k] for o in outs]) for k in outs[0]} if outs else {}
    if single:
        cat = {k: v[:, 0] for k, v in cat.items()}
    return FusionResult(cat["q_world_from_sensor"], cat["cov"], cat["gyro_bias"], cat["flags"], st)


def run_recording(rec: Recording, **kwargs) -> FusionResult:
    """:func:`run_filter` on a Recording (its sensors, rate and time stamps)."""
    return run_filter(rec.acc, rec.gyr, rec.mag, rec.rate_hz, t_ns=rec.t_ns, sensors=rec.sensors, **kwargs)
