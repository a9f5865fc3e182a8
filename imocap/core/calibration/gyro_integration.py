"""Rotations integrated from calibrated gyro samples (the pseudo-references of eq. 3.7 and 3.10).

The step from sample k to k+1 turns by the mean rate of the two samples (trapezoid rule):
q_{k+1} = q_k ⊗ exp(½(ω_k + ω_{k+1})·dt). Its error inside a move is O(dt²); over a whole move about an axis
fixed in the body, whose rate is 0 at both ends, it equals the plain sum, which is exact for the board
simulator's moves.
"""

from __future__ import annotations

import numpy as np

from imocap.core import rotations as rot


def step_rates(gyr: np.ndarray) -> np.ndarray:
    """[T−1, ..., 3] rad/s: the trapezoid rate of each step k → k+1. gyr: [T, ..., 3] calibrated rad/s."""
    return 0.5 * (gyr[1:] + gyr[:-1])


def rotation_between(gyr: np.ndarray, dt: float, start: int, stop: int) -> np.ndarray:
    """R_{s(start) from s(stop)} [..., 3, 3]: the body's rotation from sample start to sample stop.

    gyr: [T, ..., 3] calibrated rad/s; start ≤ stop: sample indices.
    """
    q = rot.identity(gyr.shape[1:-1])
    for w in step_rates(gyr[start : stop + 1]):
        q = rot.integrate_rate(q, w, dt)
    return rot.to_matrix(q)


def orientation_track(gyr: np.ndarray, dt: float) -> np.ndarray:
    """q_start_from_sensor [T, ..., 4] at every sample, integrated from sample 0 (identity there).

    gyr: [T, ..., 3] calibrated rad/s.
    """
    q = np.empty((*gyr.shape[:-1], 4))
    q[0] = rot.identity(gyr.shape[1:-1])
    for k, w in enumerate(step_rates(gyr)):
        q[k + 1] = rot.integrate_rate(q[k], w, dt)
    return q
