"""Synthetic signals for the fusion tests: a known orientation trajectory and the readings it gives.

Imported as a module (the tests folder has no packages)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from imocap.core import rotations as rot

FIELD_ENU = np.array([0.0, 15.5, -41.0])  # µT, the BROAD lab's field (ENU)
GRAVITY = 9.81


def synth(
    seconds: float = 10.0,
    rate: float = 200.0,
    rate_fn=None,
    q0: np.ndarray | None = None,
    gyr_bias: np.ndarray | float = 0.0,
    noise: bool = True,
    field: np.ndarray = FIELD_ENU,
    seed: int = 0,
    acc_world: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Readings of one sensor turning with body rate ``rate_fn(t) -> [T, 3]`` rad/s (zero: at rest).

    Returns gyr rad/s, acc m/s², mag µT [T, 3], the true q_world_from_sensor [T, 4], t_s [T].
    Noise levels are BROAD's rest values (gyro 1.8e-3 rad/s, acc 0.05 m/s², mag 0.7 µT per sample).
    acc_world: [T, 3] body acceleration in the world frame (m/s²), added to the specific force.
    """
    rng = np.random.default_rng(seed)
    T = int(round(seconds * rate))
    t = np.arange(T) / rate
    omega = np.zeros((T, 3)) if rate_fn is None else np.asarray(rate_fn(t), dtype=float)
    q = np.empty((T, 4))
    q[0] = rot.identity() if q0 is None else rot.normalize(q0)
    for k in range(1, T):
        q[k] = rot.integrate_rate(q[k - 1], omega[k], 1.0 / rate)
    f_world = np.broadcast_to([0.0, 0.0, GRAVITY], (T, 3)).copy()
    if acc_world is not None:
        f_world = f_world + acc_world
    acc = rot.rotate(rot.conj(q), f_world)
    mag = rot.rotate(rot.conj(q), np.broadcast_to(field, (T, 3)))
    gyr = omega + gyr_bias
    if noise:
        gyr = gyr + rng.normal(0, 1.8e-3, (T, 3))
        acc = acc + rng.normal(0, 0.05, (T, 3))
        mag = mag + rng.normal(0, 0.7, (T, 3))
    return {"gyr": gyr, "acc": acc, "mag": mag, "q": q, "t_s": t, "rate": rate}


def wobble(t: np.ndarray) -> np.ndarray:
    """A smooth, varied body rate (rad/s) exercising all axes, peak ≈ 2 rad/s."""
    return np.stack(
        [1.2 * np.sin(1.3 * t), 0.9 * np.sin(0.7 * t + 1.0), 1.5 * np.sin(0.45 * t + 2.0) * np.cos(0.2 * t)], axis=-1
    )


def broad_file(name_prefix: str) -> Path:
    """A shared BROAD trial, or skip the test when the data folder is absent."""
    from imocap.core.mocap.datasets import data_dir

    files = sorted((data_dir() / "broad").glob(f"{name_prefix}*.npz"))
    if not files:
        pytest.skip(f"BROAD trial {name_prefix}* not found under {data_dir() / 'broad'} (set IMOCAP_DATA)")
    return files[0]
