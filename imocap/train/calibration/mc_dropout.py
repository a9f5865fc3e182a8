"""Inference with uncertainty by Monte-Carlo dropout (thesis eq. 3.12–3.13, corrected).

M passes with independent dropout masks give means μ⁽ⁱ⁾ and aleatoric variances σₐ⁽ⁱ⁾². The predictive
variance of the mixture is the variance of the means plus the MEAN of the variances,

    σ² = 1/M Σ (μ⁽ⁱ⁾ − μ̄)²  +  1/M Σ σₐ⁽ⁱ⁾²,

where eq. 3.13 writes the second sum without the pass index, as if every pass had the same σₐ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from imocap.train.calibration.fine_tune import BoardTensors
from imocap.train.calibration.problem import TriadProblem, chunks
from imocap.train.calibration.two_tier_net import TwoTierNet


@dataclass
class Prediction:
    """Calibrated readings of a whole recording (triad unit): mean [N, T, 3]; epistemic [N, T, 3] and
    aleatoric [N, T] variances (unit²); total [N, T, 3] = epistemic + aleatoric; sigma = √total."""

    mean: np.ndarray
    epistemic: np.ndarray
    aleatoric: np.ndarray

    @property
    def total(self) -> np.ndarray:
        return self.epistemic + self.aleatoric[..., None]

    @property
    def sigma(self) -> np.ndarray:
        return np.sqrt(self.total)


def predictive_moments(means: np.ndarray, variances: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 3.12–3.13 over passes (axis 0): means [M, ..., 3], variances [M, ...] → (mean, epistemic, aleatoric)."""
    mean = means.mean(axis=0)
    return mean, ((means - mean) ** 2).mean(axis=0), variances.mean(axis=0)


def predict(net: TwoTierNet, prob: TriadProblem, passes: int = 20, seed: int = 0, window: int = 100) -> Prediction:
    """Run the net over the whole recording in windows of ``window`` (state reset per window, as trained)
    with ``passes`` dropout passes (passes = 0: one pass without dropout, zero epistemic variance)."""
    data = BoardTensors(prob)
    win = chunks(0, prob.raw.shape[1], window)
    batch = data.gather(win, window)
    gen = torch.Generator().manual_seed(seed)
    scale = prob.full_scale
    means, variances = [], []
    net.eval()
    with torch.no_grad():
        for _ in range(max(passes, 1)):
            masks = net.draw_masks(len(win), gen, train=passes > 0)
            mu_n, log_var = net(batch.y, masks)
            means.append(_unwindow(mu_n.double().numpy() * scale, win))
            variances.append(_unwindow(np.exp(log_var.double().numpy()) * prob.reference**2, win))
    mean, epi, ale = predictive_moments(np.stack(means), np.stack(variances))
    return Prediction(mean, epi, ale)


def _unwindow(x: np.ndarray, win: np.ndarray) -> np.ndarray:
    """[N, B, L, ...] windowed → [N, T, ...] concatenated (padding dropped)."""
    return np.concatenate([x[:, i, : b - a] for i, (a, b) in enumerate(win)], axis=1)
