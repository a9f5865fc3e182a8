"""Fusion of the accelerometer and magnetometer corrections by information weighting, eq. 4.22–4.23.

The thesis corrects the predicted state once with the accelerometer (X_a, P_a) and once with the
magnetometer (X_m, P_m), each from the same prediction, and fuses
``P = (P_a⁻¹ + P_m⁻¹)⁻¹``, ``X = P (P_a⁻¹ X_a + P_m⁻¹ X_m)``. Both P_a and P_m already contain the
prediction's information P⁻⁻¹, so that formula counts the prior twice: the fused covariance is
too small (over-confident) and the state is pulled towards the prediction. For two measurements
with independent errors corrected from one prior, the exact fused posterior is

    P⁻¹ = P_a⁻¹ + P_m⁻¹ − P⁻⁻¹,        δθ = P (P_a⁻¹ δθ_a + P_m⁻¹ δθ_m)

(the prior's own correction is zero in the error state), which equals the joint Kalman update
with both measurements. We use this corrected form; :func:`fuse_thesis` keeps the literal one
for comparison.
"""

from __future__ import annotations

import numpy as np


def fuse(
    P_prior: np.ndarray, dtheta_a: np.ndarray, P_a: np.ndarray, dtheta_m: np.ndarray, P_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Corrected eq. 4.22–4.23: fused (δθ [3], P [3, 3]) of two corrections from one prior.

    A skipped measurement is passed as δθ = 0 and P = P_prior; the result is then the other one.
    """
    info_a = np.linalg.inv(P_a)
    info_m = np.linalg.inv(P_m)
    info = info_a + info_m - np.linalg.inv(P_prior)
    P = np.linalg.inv(info)
    P = 0.5 * (P + P.T)
    return P @ (info_a @ dtheta_a + info_m @ dtheta_m), P


def fuse_thesis(
    dtheta_a: np.ndarray, P_a: np.ndarray, dtheta_m: np.ndarray, P_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Literal eq. 4.22–4.23 (counts the prior twice; kept to show the difference in tests)."""
    info_a = np.linalg.inv(P_a)
    info_m = np.linalg.inv(P_m)
    P = np.linalg.inv(info_a + info_m)
    return P @ (info_a @ dtheta_a + info_m @ dtheta_m), P
