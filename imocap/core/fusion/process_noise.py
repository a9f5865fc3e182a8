"""Process noise of the orientation prediction, thesis eq. 4.10.

The orientation error is kept in the world frame (``q_true = exp(δθ) ⊗ q_est``), so the
prediction's Jacobian F of eq. 4.9 is the identity and an isotropic Q stays isotropic under
rotation: ``P⁻ = P + Q``. Q grows with the rate because scale-factor and misalignment errors of
the gyroscope turn into orientation error in proportion to the angle turned.
"""

from __future__ import annotations

import numpy as np

from imocap.core.fusion.params import Ekf2Params


def process_variance(omega_norm: np.ndarray | float, dt: np.ndarray | float, p: Ekf2Params) -> np.ndarray:
    """Per-axis variance Q_ii (rad²) added over one step, eq. 4.10.

    ``Q_ii = dt · (q_variance + q_scale · max(|ω̄| − q_threshold, 0))``. omega_norm: [...] rad/s,
    |ω̄| of the bias-corrected averaged rate; dt: s. Returns [...] rad².
    """
    excess = np.maximum(np.asarray(omega_norm, dtype=float) - p.q_threshold, 0.0)
    return np.asarray(dt, dtype=float) * (p.q_variance + p.q_scale * excess)


def predict_covariance(P: np.ndarray, q_var: np.ndarray | float) -> np.ndarray:
    """Eq. 4.9 with F = I (world-frame error): ``P⁻ = P + Q_ii·I``. P: [..., 3, 3] rad²; q_var: [...]."""
    return P + np.asarray(q_var, dtype=float)[..., None, None] * np.eye(3)
