"""The trained net as a calibration file's linear model: S, b and σ per triad (the run-time product).

The net's MC-mean output x̂ over the whole protocol recording is fitted by least squares as
x̂ = M y + c from the raw readings y; then y = S x + b with S = M⁻¹, b = −M⁻¹ c, which ingest and fusion
apply (``TriadCalibration``). σ is the RMS of the predicted 1-σ per axis, at rest and in motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from imocap.train.calibration.mc_dropout import Prediction
from imocap.train.calibration.problem import STATIC


@dataclass
class DistilledTriad:
    """Per sensor: S [N, 3, 3], b [N, 3] (triad unit), sigma_static / sigma_dynamic [N, 3] (triad unit)."""

    S: np.ndarray
    b: np.ndarray
    sigma_static: np.ndarray
    sigma_dynamic: np.ndarray


def fit_linear(raw: np.ndarray, calibrated: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares S [N, 3, 3], b [N, 3] with calibrated ≈ S⁻¹ (raw − b); raw, calibrated [N, T, 3]."""
    n, t, _ = raw.shape
    design = np.concatenate([raw, np.ones((n, t, 1))], axis=-1)  # [N, T, 4]
    coef = np.stack([np.linalg.lstsq(design[i], calibrated[i], rcond=None)[0] for i in range(n)])  # [N, 4, 3]
    M = np.swapaxes(coef[:, :3], 1, 2)
    c = coef[:, 3]
    S = np.linalg.inv(M)
    return S, -np.einsum("nij,nj->ni", S, c)


def distill(raw: np.ndarray, labels: np.ndarray, pred: Prediction) -> DistilledTriad:
    """S, b fitted to the MC-mean; σ at rest and in motion from the predicted variance."""
    S, b = fit_linear(raw, pred.mean)
    static = labels == STATIC
    var = pred.total
    sig_s = np.sqrt(var[:, static].mean(axis=1)) if static.any() else np.full((raw.shape[0], 3), np.nan)
    sig_d = np.sqrt(var[:, ~static].mean(axis=1)) if (~static).any() else np.full((raw.shape[0], 3), np.nan)
    return DistilledTriad(S, b, sig_s, sig_d)
