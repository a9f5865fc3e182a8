"""Magnetometer measurement: field prediction (eq. 4.19), consistency tests and the heading update.

Eq. 4.19 predicts the current field in the sensor frame from the previous one and the gyroscope's
incremental rotation, ``m_k^p = q_Δ* ⊗ m_{k−1} ⊗ q_Δ`` (a world-fixed vector seen from a sensor
that turned by q_Δ). The thesis uses its residual as the measurement, but that residual does not
depend on the orientation at all — it carries no absolute heading, and a filter that used only it
would drift in heading like the gyroscope. We therefore split the roles:

- the 4.19 residual is a *consistency test*: if the field seen through the gyroscope stays put,
  the environment is homogeneous where the sensor moves; if not, the field is being disturbed
  (eq. 4.20 raises the covariance, see adaptive_covariance.py). Per-sample residuals are
  dominated by noise (0.9° per sample on BROAD), so both the "previous field" and the current
  one are low-passed while being carried along by the gyroscope (``mag_slow_tau``, ``mag_fast_tau``);
- the *heading update* compares the horizontal direction of the measured field, rotated into
  the world with the predicted orientation, to a reference direction (magnetic north, +y in ENU,
  or the heading kept at the last reference change, see mag_reference.py). It is a scalar
  measurement ψ = atan2(u_x, u_y) − ψ_ref with the exact Jacobian, which includes how a tilt
  error shifts the measured heading (by tan(dip) for a tilt about north) — so the filter neither
  confuses tilt error with heading error nor lets the field correct tilt much.
"""

from __future__ import annotations

import numpy as np

from imocap.core import rotations as rot
from imocap.core.fusion.acc_update import kalman_update


def predict_field(m_prev_sensor: np.ndarray, q_delta: np.ndarray) -> np.ndarray:
    """Eq. 4.19: previous field [..., 3] carried into the current sensor frame by q_Δ [..., 4].

    q_Δ = q_{k−1}⁻¹ ⊗ q_k is the sensor's own rotation over the step (from the gyroscope).
    """
    return rot.rotate(rot.conj(q_delta), m_prev_sensor)


def carry_and_blend(m_smooth: np.ndarray, q_delta: np.ndarray, m_unit: np.ndarray, alpha: float) -> np.ndarray:
    """Gyro-propagated low-pass of a unit field direction: predict by eq. 4.19, then blend in the sample.

    m_smooth, m_unit: [3] unit vectors in the sensor frame; alpha: blend factor 1 − exp(−dt/τ).
    Returns the new unit vector [3].
    """
    pred = predict_field(m_smooth, q_delta)
    out = pred + alpha * (m_unit - pred)
    return out / np.linalg.norm(out)


def angle_between_vectors(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (rad) between two 3-vectors, robust near 0 and π."""
    return float(np.arctan2(np.linalg.norm(np.cross(a, b)), np.dot(a, b)))


def heading_residual(q_pred: np.ndarray, mag_unit: np.ndarray, psi_ref: float) -> tuple[float, np.ndarray, float]:
    """Heading residual z (rad), its Jacobian H [3] and the horizontal fraction² h² of the field.

    q_pred: [4] predicted q_world_from_sensor; mag_unit: [3] unit field in the sensor frame;
    psi_ref: rad, heading of the reference field (0: the field points north, +y).
    With u = R⁻ m̂ the field in the world frame, ψ(u) = atan2(u_x, u_y) is the turn about up that
    brings u's horizontal part onto north, so z = wrap(ψ(u) − ψ_ref) is the heading correction.
    Linearised in the world-frame error δθ: z ≈ H δθ with
    ``H = [−u_z u_x / h², −u_z u_y / h², 1]``, h² = u_x² + u_y².
    """
    u = rot.rotate(q_pred, mag_unit)
    h2 = u[0] ** 2 + u[1] ** 2
    z = float(np.angle(np.exp(1j * (np.arctan2(u[0], u[1]) - psi_ref))))
    H = np.array([-u[2] * u[0] / h2, -u[2] * u[1] / h2, 1.0])
    return z, H, float(h2)


def heading_update(P: np.ndarray, z: float, H: np.ndarray, r_var: float) -> tuple[np.ndarray, np.ndarray]:
    """Magnetometer heading correction (δθ_m [3], P_m [3, 3]); r_var: rad², variance of z."""
    return kalman_update(P, np.array([z]), H[None, :], np.array([r_var]))


def field_update_3d(
    P: np.ndarray, q_pred: np.ndarray, mag_unit: np.ndarray, m_ref_world: np.ndarray, r_var: float
) -> tuple[np.ndarray, np.ndarray]:
    """EKF#1's full 3-D field update: residual ``R⁻ m̂ − m_ref`` in the world frame, H = [m_ref]×.

    m_ref_world: [3] unit reference field (ENU). Corrects tilt as well as heading (the baseline's
    weakness under magnetic disturbance). Returns (δθ [3], P_m [3, 3]).
    """
    u = rot.rotate(q_pred, mag_unit)
    # u ≈ m_ref + m_ref × δθ  →  residual u − m_ref = [m_ref]× δθ
    mx, my, mz = m_ref_world
    H = np.array([[0.0, -mz, my], [mz, 0.0, -mx], [-my, mx, 0.0]])
    return kalman_update(P, u - m_ref_world, H, np.array([r_var, r_var, r_var]))
