"""BiRAE, the thesis' bidirectional recurrent autoencoder (§7.5.1), in torch.

``x [B, T, 30] → relu(Linear(30 → H)) · mask → L-layer Bi-LSTM(H) → linear heads mu, logsig [B, T, 45]``.

Dropout is a multiplication by a mask (``[B, T, H]``, already scaled by ``1/(1-p)``), so that the
exported ONNX graph takes the MC-dropout mask as an input (``docs/pose-runtime-notes.md`` §2:
onnxruntime's optimizer silently removes a ``Dropout`` node). ``logsig`` is log σ (rad) of each
exp-map component.

With ``aux > 0`` the model has a third head that reconstructs ``aux`` of its inputs (§7.5.4: the
3-parameter+rate model reconstructs the angular rates, an auxiliary task as DIP's acceleration
reconstruction); it is used only in training (:meth:`BiRAE.forward_aux`), the exported graph has
mu and logsig only.
"""

from __future__ import annotations

import torch
from torch import nn

from imocap.core.pose.features import N_INPUTS, N_OUTPUTS


class BiRAE(nn.Module):
    """hidden: H (input layer and LSTM width per direction); layers: stacked Bi-LSTM layers; p: dropout;
    aux: width of the auxiliary input-reconstruction head (0: none)."""

    def __init__(
        self,
        hidden: int = 512,
        layers: int = 2,
        p: float = 0.2,
        n_in: int = N_INPUTS,
        n_out: int = N_OUTPUTS,
        aux: int = 0,
    ):
        super().__init__()
        if not 0.0 <= p < 1.0:
            raise ValueError(f"dropout p must be in [0, 1), got {p}")
        self.hidden, self.layers, self.p, self.n_in, self.n_out = hidden, layers, p, n_in, n_out
        self.inp = nn.Linear(n_in, hidden)
        self.lstm = nn.LSTM(hidden, hidden, num_layers=layers, bidirectional=True, batch_first=True)
        self.mu = nn.Linear(2 * hidden, n_out)
        self.logsig = nn.Linear(2 * hidden, n_out)
        self.aux = aux
        self.rec = nn.Linear(2 * hidden, aux) if aux > 0 else None

    def config(self) -> dict:
        return {
            "hidden": self.hidden,
            "layers": self.layers,
            "p": self.p,
            "n_in": self.n_in,
            "n_out": self.n_out,
            "aux": self.aux,
        }

    def dropout_mask(self, shape: tuple[int, int], generator: torch.Generator | None = None) -> torch.Tensor:
        """A [B, T, H] dropout mask scaled by 1/(1-p) (independent per sample, time step and unit)."""
        keep = torch.rand((*shape, self.hidden), generator=generator) >= self.p
        return keep.to(torch.float32) / (1.0 - self.p)

    def forward(self, x: torch.Tensor, mask: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """mu, logsig [B, T, n_out] from x [B, T, n_in].

        mask None: no dropout in eval mode (the same as an all-ones mask), a fresh mask in train mode.
        """
        mu, logsig, _ = self._run(x, mask, False)
        return mu, logsig

    def forward_aux(self, x: torch.Tensor, mask: torch.Tensor | None = None):
        """mu, logsig and the auxiliary reconstruction [B, T, aux] (training only)."""
        return self._run(x, mask, True)

    def _run(self, x, mask, aux: bool):
        h = torch.relu(self.inp(x))
        if mask is not None:
            h = h * mask
        elif self.training and self.p > 0:
            h = h * self.dropout_mask(x.shape[:2]).to(h.device)
        y, _ = self.lstm(h)
        rec = self.rec(y) if aux and self.rec is not None else None
        return self.mu(y), self.logsig(y), rec


def gaussian_nll(
    mu: torch.Tensor, logsig: torch.Tensor, y: torch.Tensor, weight: torch.Tensor | None = None
) -> torch.Tensor:
    """Mean Gaussian NLL per component (eq. 7.6 up to the constant and a factor 2).

    0.5·((y-mu)/σ)² + log σ, with σ = exp(logsig); weight [B, T] (1 valid frame, 0 padding).
    """
    z = (y - mu) * torch.exp(-logsig)
    nll = 0.5 * z * z + logsig
    if weight is None:
        return nll.mean()
    w = weight.unsqueeze(-1).expand_as(nll)
    return (nll * w).sum() / w.sum().clamp_min(1.0)


def n_params(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
