"""The two-tier calibration network (thesis Fig. 3.14–3.15), one per triad kind, batched over the board's sensors.

Per sensor n (its own weights; every tensor has the sensor axis first):

    y_n   = y / full_scale                                   raw reading normalised to full scale   [3]
    z     = W_in y_n + c_in                                  K weak learners, 3 nodes each         [3K]
    h     = tanh(z)                                          the hidden layer of Fig. 3.15          [3K]
    s     = LSTM(16)(dropout(h))                             the fusion ("bagging") layer          [16]
    mu_n  = mean_k z_k  +  ε (W_out dropout(s) + b_out)      calibrated reading / full_scale         [3]
    log σ² = W_var dropout(s) + b_var                        aleatoric log-variance (reference unit²) []

Weak learner k has z_k = S_k⁻¹ y_n − S_k⁻¹ b_k / full_scale, so at full scale the hidden nodes see ±1
(§3.7.1). The skip term ``mean_k z_k`` (the weak ensemble itself, each learner dropped with the dropout
rate) is our addition to the thesis: with the LSTM and output randomly initialised as §3.7.2 says, the
initial net would throw the weak learners' calibration away and the kinematic constraints alone leave
a rotation of every triad free (the norms of eq. 3.6/3.8 do not see it). With W_out = 0 at the start the
Ours-I net *is* the weak ensemble, and fine-tuning learns the correction. Model-II draws every weight at
random (PyTorch's default ranges), the same architecture.

ε = reference / full_scale puts the correction in the reference unit (rad/s, g, field norm): a weight of
0.01 then moves the output by 1 % of g, not 1 % of full scale (16 g), which Adam's steps of ~lr need.

Dropout masks are drawn per sequence and held over its samples (variational dropout), so one MC pass
is one thinned network applied to a whole window.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

#: Every tensor of the calibration nets: float32 is twice as fast as float64 on CPU here and resolves
#: 4e-9 of full scale at the readings' size (~0.06 of full scale), far below the errors sought (~1e-5).
DTYPE = torch.float32


@dataclass
class DropoutMasks:
    """Per-sequence masks (already scaled by 1/keep): learners [N, B, K] (weights summing to 1 over k),
    hidden [N, B, 3K], fusion [N, B, H]."""

    learners: torch.Tensor
    hidden: torch.Tensor
    fusion: torch.Tensor


class TwoTierNet(nn.Module):
    """Weak-learner tanh layer → LSTM(hidden) → calibrated reading + log-variance, for N sensors at once.

    n_sensors: N; n_learners: K weak learners per sensor (5 in the thesis); hidden: LSTM size (16);
    dropout: rate of every dropout (0.2); correction_scale: ε = reference / full_scale.
    Forward takes y_n [N, B, T, 3] (raw / full scale).
    """

    def __init__(
        self, n_sensors: int, n_learners: int = 5, hidden: int = 16, dropout: float = 0.2, correction_scale: float = 1.0
    ):
        super().__init__()
        n, d, h = n_sensors, 3 * n_learners, hidden
        self.n_sensors, self.n_learners, self.hidden, self.dropout = n, n_learners, hidden, dropout
        self.correction_scale = correction_scale
        self.W_in = nn.Parameter(torch.zeros(n, d, 3, dtype=DTYPE))
        self.c_in = nn.Parameter(torch.zeros(n, d, dtype=DTYPE))
        self.W_x = nn.Parameter(torch.zeros(n, 4 * h, d, dtype=DTYPE))
        self.W_h = nn.Parameter(torch.zeros(n, 4 * h, h, dtype=DTYPE))
        self.b_lstm = nn.Parameter(torch.zeros(n, 4 * h, dtype=DTYPE))
        self.W_out = nn.Parameter(torch.zeros(n, 3, h, dtype=DTYPE))
        self.b_out = nn.Parameter(torch.zeros(n, 3, dtype=DTYPE))
        self.W_var = nn.Parameter(torch.zeros(n, 1, h, dtype=DTYPE))
        self.b_var = nn.Parameter(torch.zeros(n, 1, dtype=DTYPE))

    # ---- initialisation ------------------------------------------------------------------------------
    def init_from_weak(self, S_inv: np.ndarray, b: np.ndarray, full_scale: float, log_var0: float, gen) -> None:
        """Ours-I (§3.7.2): hidden layer from the weak learners S_inv [N, K, 3, 3], b [N, K, 3] (triad unit);
        LSTM random; output zero (the net starts as the weak ensemble); log-variance bias log_var0."""
        S_inv_t = torch.as_tensor(S_inv, dtype=DTYPE)
        offset = torch.einsum("nkij,nkj->nki", S_inv_t, torch.as_tensor(b, dtype=DTYPE)) / full_scale
        with torch.no_grad():
            self.W_in.copy_(S_inv_t.reshape(self.n_sensors, -1, 3))
            self.c_in.copy_(-offset.reshape(self.n_sensors, -1))
            self._init_lstm(gen)
            self.W_out.zero_()
            self.b_out.zero_()
            self._init_var(gen, log_var0)

    def init_random(self, log_var0: float, gen) -> None:
        """Model-II: every layer drawn at random in PyTorch's default ranges U(±1/√fan_in)."""
        with torch.no_grad():
            _uniform(self.W_in, 1.0 / math.sqrt(3.0), gen)
            _uniform(self.c_in, 1.0 / math.sqrt(3.0), gen)
            self._init_lstm(gen)
            _uniform(self.W_out, 1.0 / math.sqrt(self.hidden), gen)
            _uniform(self.b_out, 1.0 / math.sqrt(self.hidden), gen)
            self._init_var(gen, log_var0)

    def _init_lstm(self, gen) -> None:
        bound = 1.0 / math.sqrt(self.hidden)
        for p in (self.W_x, self.W_h, self.b_lstm):
            _uniform(p, bound, gen)
        self.b_lstm[:, self.hidden : 2 * self.hidden] += 1.0  # forget-gate bias 1 (Jozefowicz et al. 2015)
        # gate order along 4H: input, forget, output (sigmoid), then the candidate (tanh)

    def _init_var(self, gen, log_var0: float) -> None:
        _uniform(self.W_var, 1.0 / math.sqrt(self.hidden), gen)
        self.b_var.fill_(log_var0)

    def keep_rotation(self) -> None:
        """Hold every weak learner's rotation at its initial value (the gauge): W_k ← Q0_k · sym(Q0_kᵀ W_k).

        Self-calibration cannot see a rotation of a triad (the norms of eq. 3.6 are blind to it; see
        imocap.core.calibration.gauge), so without this the optimiser's noise random-walks it. Q0_k is the
        orthogonal factor of the initial W_k (polar decomposition), stored on the first call."""
        with torch.no_grad():
            W = self.W_in.reshape(self.n_sensors, self.n_learners, 3, 3)
            if not hasattr(self, "_Q0"):
                U, _, Vh = torch.linalg.svd(W)
                self._Q0 = U @ Vh
            D = self._Q0.transpose(-1, -2) @ W
            self.W_in.copy_((self._Q0 @ (0.5 * (D + D.transpose(-1, -2)))).reshape_as(self.W_in))

    def weak_layer(self) -> list[nn.Parameter]:
        """The weak-learner (hidden) layer's parameters, trained at their own learning rate."""
        return [self.W_in, self.c_in]

    def fusion_layers(self) -> list[nn.Parameter]:
        """LSTM and output layer."""
        return [self.W_x, self.W_h, self.b_lstm, self.W_out, self.b_out]

    def variance_head(self) -> list[nn.Parameter]:
        """The log-variance head."""
        return [self.W_var, self.b_var]

    # ---- dropout ---------------------------------------------------------------------------------------
    def draw_masks(self, batch: int, gen: torch.Generator | None, train: bool = True) -> DropoutMasks:
        """Masks for a batch of B sequences: random when ``train`` (or for MC inference), else all-keep."""
        n, k, h = self.n_sensors, self.n_learners, self.hidden
        ones = torch.ones
        if not train or self.dropout == 0.0:
            return DropoutMasks(
                ones(n, batch, k, dtype=DTYPE) / k, ones(n, batch, 3 * k, dtype=DTYPE), ones(n, batch, h, dtype=DTYPE)
            )
        keep = 1.0 - self.dropout
        learners = (torch.rand(n, batch, k, generator=gen, dtype=DTYPE) < keep).to(DTYPE)
        learners[learners.sum(-1) == 0] = 1.0  # never drop every learner
        hidden = (torch.rand(n, batch, 3 * k, generator=gen, dtype=DTYPE) < keep).to(DTYPE) / keep
        fusion = (torch.rand(n, batch, h, generator=gen, dtype=DTYPE) < keep).to(DTYPE) / keep
        return DropoutMasks(learners / learners.sum(-1, keepdim=True), hidden, fusion)

    # ---- forward ---------------------------------------------------------------------------------------
    def forward(self, y_n: torch.Tensor, masks: DropoutMasks) -> tuple[torch.Tensor, torch.Tensor]:
        """y_n [N, B, T, 3] raw / full scale → (mu_n [N, B, T, 3] calibrated / full scale, log_var [N, B, T])."""
        n, b, t, _ = y_n.shape
        z = torch.einsum("nbti,ndi->nbtd", y_n, self.W_in) + self.c_in[:, None, None, :]
        z_k = z.reshape(n, b, t, self.n_learners, 3)
        ensemble = torch.einsum("nbtki,nbk->nbti", z_k, masks.learners)
        hidden = torch.tanh(z) * masks.hidden[:, :, None, :]
        fused = self._lstm(hidden) * masks.fusion[:, :, None, :]
        correction = torch.einsum("nbth,nih->nbti", fused, self.W_out) + self.b_out[:, None, None, :]
        mu_n = ensemble + self.correction_scale * correction
        log_var = torch.einsum("nbth,nih->nbti", fused, self.W_var)[..., 0] + self.b_var[:, None, None, 0]
        return mu_n, log_var

    def _lstm(self, x: torch.Tensor) -> torch.Tensor:
        """Per-sensor LSTM over time: x [N, B, T, D] → hidden states [N, B, T, H] (zero initial state)."""
        n, b, t, _ = x.shape
        h_size = self.hidden
        gates_x = torch.einsum("nbtd,ngd->nbtg", x, self.W_x) + self.b_lstm[:, None, None, :]
        h = x.new_zeros(n, b, h_size)
        c = x.new_zeros(n, b, h_size)
        W_hT = self.W_h.transpose(1, 2)
        out = []
        for gx in gates_x.unbind(2):  # unbind once: indexing per step would back-propagate a full-size zero tensor each
            g = torch.baddbmm(gx, h, W_hT)
            sig = torch.sigmoid(g[..., : 3 * h_size])
            i, f, o = sig.split(h_size, dim=-1)
            c = f * c + i * torch.tanh(g[..., 3 * h_size :])
            h = o * torch.tanh(c)
            out.append(h)
        return torch.stack(out, dim=2)


def _uniform(p: torch.Tensor, bound: float, gen) -> None:
    p.copy_((torch.rand(p.shape, generator=gen, dtype=p.dtype) * 2.0 - 1.0) * bound)
