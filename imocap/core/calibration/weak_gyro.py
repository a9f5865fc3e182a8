"""Gyroscope weak model from full level turns (thesis eq. 3.5, fixed).

During a level turn the board turns about the table's normal u, which is fixed in every sensor's frame.
Over whole turns (segmented by eq. 3.4) the bias-free raw gyro integrates to v = S_g·(Θ u) with Θ = ±2πk
(k full turns). With the turns of three or more board orientations (non-coplanar u) the 9 entries of S_g
follow from V = S_g W, W = [Θ_i u_i]: S_g = V Wᵀ (W Wᵀ)⁻¹, for a triplet S_g = V W⁻¹ (3.5c).

Fix of the thesis: (3.5a) writes the true axis as the normalised *raw* rate ω̂ = S_g u / |S_g u|, which
makes A_g Y_g⁻¹ a matrix that only rescales along the ω̂_i and never sees the misalignment. Here the true
axis u comes from the accelerometer (calibrated beforehand): the rotation-weighted mean of its readings over
whole turns, Σ a_k |ω_k| ∝ (u·a₀) u, which points along u even on a table that is not level (gravity then
circles u on a cone).
"""

from __future__ import annotations

import numpy as np


def interval_integral(x: np.ndarray, start: float, stop: float) -> np.ndarray:
    """∫ x over sample positions [start, stop) [..., D], in samples: x linear between samples (trapezoid) with
    the Euler–Maclaurin end correction −(x′(stop) − x′(start))/12 (x′ by central differences, linear between
    samples).

    x: [T, ..., D]; start, stop: fractional sample positions (0 ≤ start ≤ stop ≤ T − 1). Over whole moves
    whose rate and its slope are 0 at both ends this equals the plain sum, which is exact for the board
    simulator; inside a move its error is O(dt⁴) (the plain trapezoid's is O(dt²)).
    """
    return _primitive(x, stop) - _primitive(x, start)


def _primitive(x: np.ndarray, p: float) -> np.ndarray:
    k = min(int(np.floor(p)), x.shape[0] - 2)
    f = p - k
    whole = 0.5 * (x[0] + x[k]) + x[1:k].sum(axis=0) if k > 0 else np.zeros(x.shape[1:])
    return whole + f * x[k] + 0.5 * f * f * (x[k + 1] - x[k]) - _slope(x, k, f) / 12.0


def _slope(x: np.ndarray, k: int, f: float) -> np.ndarray:
    """dx/d(sample) at position k + f: central differences at k and k + 1, linear between."""
    d = [0.5 * (x[min(j + 1, x.shape[0] - 1)] - x[max(j - 1, 0)]) for j in (k, k + 1)]
    return (1.0 - f) * d[0] + f * d[1]


def turn_integral(gyr_raw: np.ndarray, bias: np.ndarray, dt: float, start: float, stop: float) -> np.ndarray:
    """v [..., 3] rad: ∫ (ω_raw − b) dt over sample positions [start, stop) (:func:`interval_integral`).

    gyr_raw: [T, ..., 3] rad/s; bias: [..., 3] rad/s.
    """
    a, z = int(np.floor(start)), min(int(np.ceil(stop)) + 1, gyr_raw.shape[0])
    return interval_integral(gyr_raw[a:z] - bias, start - a, stop - a) * dt


def turn_axis(acc_cal: np.ndarray, gyr_raw: np.ndarray, bias: np.ndarray, start: float, stop: float) -> np.ndarray:
    """u [..., 3] unit: the turn axis in the accelerometer's frame (up), ∫ a |ω − b| dt normalised.

    acc_cal: [T, ..., 3] calibrated m/s²; gyr_raw: [T, ..., 3] rad/s; bias [..., 3] rad/s.
    """
    a, z = int(np.floor(start)), min(int(np.ceil(stop)) + 1, gyr_raw.shape[0])
    rate = np.linalg.norm(gyr_raw[a:z] - bias, axis=-1, keepdims=True)
    u = interval_integral(acc_cal[a:z] * rate, start - a, stop - a)
    return u / np.linalg.norm(u, axis=-1, keepdims=True)


def gyro_scale_from_turns(v: np.ndarray, axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """S_g [3, 3] from K ≥ 3 turn sets (3.5): v [K, 3] rad raw integrals, axes [K, 3] unit true axes, angles
    [K] signed rad (±2π·turns). Raises ValueError when the axes are (nearly) coplanar."""
    W = (np.asarray(angles, dtype=float)[:, None] * np.asarray(axes, dtype=float)).T  # [3, K]
    V = np.asarray(v, dtype=float).T
    G = W @ W.T
    if np.linalg.cond(G) > 1e6:
        raise ValueError("gyro (3.5): the turn axes are coplanar; turn the board in three different orientations")
    return V @ W.T @ np.linalg.inv(G)


def turn_sign(v: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """[K] ±1: the direction of each turn set about its up axis (S_g ≈ I). v, axes: [K, 3]."""
    return np.sign(np.sum(v * axes, axis=-1))
