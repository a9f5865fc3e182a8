"""BiRAE split into its directions, for streaming inference: the forward LSTM state is carried between calls.

The offline model (:class:`imocap.train.birae.BiRAE`) runs a whole window in both directions at every call, so an
online server that emits ``h`` frames per call from a window of ``past + future + h - 1`` frames spends most of its
time recomputing the past. This graph computes, per call, only what the new frames change:

    inputs   x_now [B, h, 30], mask_now [B, h, H]       the h frames emitted by this call
             x_ahead [B, F, 30], mask_ahead [B, F, H]   the F frames after them (look-ahead, F ≥ 1)
             h0, c0 [L, B, H]                          forward-LSTM state of each layer before x_now (zeros at start)
    outputs  mu, logsig [B, h, 45]                      as the offline model's, for the h frames
             h1, c1 [L, B, H]                          forward state after x_now (the next call's h0, c0)

Per layer: the forward direction runs over x_now from the carried state (that state is committed) and over x_ahead
from there (not committed; the last layer skips it); the backward direction runs from zero state at the newest frame
back over x_ahead and x_now. The cost per call is (h + F) + (h + F) steps in the first layer and h + (h + F) in the
second, against 2·2·(past + F + h - 1) for the window recompute: 110 against 656 LSTM steps at 130/30, h = 5.

What it computes: frame k is predicted from *all* frames before it (through the carried state) and the ``F`` frames
after the newest frame of its call; a window server sees at most ``past - 1`` frames before. With one call over a
whole sequence from zero state (``h = T - F``) the output equals the offline model's on those frames, which the
tests check. Weights are the offline model's (copied, not retrained).
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from imocap.train.birae import BiRAE
from imocap.train.export import write_onnx

STREAM_INPUTS = ("x_now", "mask_now", "x_ahead", "mask_ahead", "h0", "c0")
STREAM_OUTPUTS = ("mu", "logsig", "h1", "c1")


def _direction(bi: nn.LSTM, layer: int, reverse: bool) -> nn.LSTM:
    """One direction of one layer of ``bi`` as a unidirectional single-layer LSTM with the same weights."""
    n_in = bi.input_size if layer == 0 else 2 * bi.hidden_size
    one = nn.LSTM(n_in, bi.hidden_size, batch_first=True)
    suffix = f"l{layer}" + ("_reverse" if reverse else "")
    with torch.no_grad():
        for name in ("weight_ih", "weight_hh", "bias_ih", "bias_hh"):
            getattr(one, f"{name}_l0").copy_(getattr(bi, f"{name}_{suffix}"))
    return one


class BiRAEStream(nn.Module):
    """The streaming form of a trained BiRAE (see the module docstring); eval only, no dropout of its own."""

    def __init__(self, model: BiRAE):
        super().__init__()
        self.hidden, self.layers = model.hidden, model.layers
        self.inp, self.mu, self.logsig = model.inp, model.mu, model.logsig
        self.fwd = nn.ModuleList(_direction(model.lstm, k, False) for k in range(model.layers))
        self.bwd = nn.ModuleList(_direction(model.lstm, k, True) for k in range(model.layers))
        self.eval()

    def forward(self, x_now, mask_now, x_ahead, mask_ahead, h0, c0):
        now = torch.relu(self.inp(x_now)) * mask_now
        ahead = torch.relu(self.inp(x_ahead)) * mask_ahead
        n = now.shape[1]
        hs, cs = [], []
        for k in range(self.layers):
            y_now, (h, c) = self.fwd[k](now, (h0[k : k + 1], c0[k : k + 1]))
            hs.append(h)
            cs.append(c)
            y_back = torch.flip(self.bwd[k](torch.flip(torch.cat([now, ahead], 1), [1]))[0], [1])
            last = k == self.layers - 1
            if not last:
                y_ahead, _ = self.fwd[k](ahead, (h, c))
                ahead = torch.cat([y_ahead, y_back[:, n:]], -1)
            now = torch.cat([y_now, y_back[:, :n]], -1)
        return self.mu(now), self.logsig(now), torch.cat(hs), torch.cat(cs)


def export_stream_onnx(model: BiRAE, path: str | Path) -> Path:
    """Write the streaming graph of ``model`` to ``path`` (fp32 ONNX, dynamic B, h, F); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    net = BiRAEStream(model.eval())
    B, h, F, H, L = 2, 5, 30, model.hidden, model.layers
    args = (
        torch.zeros(B, h, model.n_in),
        torch.ones(B, h, H),
        torch.zeros(B, F, model.n_in),
        torch.ones(B, F, H),
        torch.zeros(L, B, H),
        torch.zeros(L, B, H),
    )
    axes = {
        "x_now": {0: "B", 1: "h"},
        "mask_now": {0: "B", 1: "h"},
        "x_ahead": {0: "B", 1: "F"},
        "mask_ahead": {0: "B", 1: "F"},
        "h0": {1: "B"},
        "c0": {1: "B"},
        "mu": {0: "B", 1: "h"},
        "logsig": {0: "B", 1: "h"},
        "h1": {1: "B"},
        "c1": {1: "B"},
    }
    return write_onnx(net, args, path, STREAM_INPUTS, STREAM_OUTPUTS, axes)


STREAM_FILE = "stream.onnx"


def stream_agreement(stream_path: str | Path, full_path: str | Path, T: int = 120, F: int = 30, seed: int = 0) -> float:
    """Max |Δ| over mu and logsig between one streaming call over a whole random sequence from zero state
    (``h = T - F``) and the offline graph ``full_path`` on the same frames, ones and random masks."""
    import numpy as np

    from imocap.train.export import ort_session

    full, stream = ort_session(full_path), ort_session(stream_path)
    H = full.get_inputs()[1].shape[2]
    L = stream.get_inputs()[4].shape[0]
    rng = np.random.default_rng(seed)
    worst = 0.0
    for B in (1, 3):
        x = rng.normal(size=(B, T, 30)).astype(np.float32)
        for mask in (np.ones((B, T, H), np.float32), (rng.random((B, T, H)) >= 0.2).astype(np.float32) / 0.8):
            mu, logsig = full.run(["mu", "logsig"], {"x": x, "mask": mask})
            z = np.zeros((L, B, H), np.float32)
            parts = (x[:, : T - F], mask[:, : T - F], x[:, T - F :], mask[:, T - F :], z, z)
            mu_s, logsig_s = stream.run(["mu", "logsig"], dict(zip(STREAM_INPUTS, parts, strict=True)))
            worst = max(worst, float(np.abs(mu_s - mu[:, : T - F]).max()))
            worst = max(worst, float(np.abs(logsig_s - logsig[:, : T - F]).max()))
    return worst


def add_stream(model: BiRAE, folder: str | Path, tolerance: float = 1e-4) -> dict:
    """Write ``folder``/stream.onnx from ``model`` and record it in ``folder``/model.json (key ``stream``).

    ``model`` must be the model of ``folder``/model.onnx: its streaming graph is checked against that file
    (:func:`stream_agreement`), and a mismatch above ``tolerance`` raises ValueError (nothing is recorded)."""
    import json

    from imocap.train.export import sha256

    folder = Path(folder)
    card_path = folder / "model.json"
    card = json.loads(card_path.read_text())
    tmp = export_stream_onnx(model, folder / f".{STREAM_FILE}.new")
    diff = stream_agreement(tmp, folder / card.get("file", "model.onnx"))
    if not diff <= tolerance:
        tmp.unlink()
        raise ValueError(
            f"the streaming graph differs from {folder / card.get('file', 'model.onnx')} by {diff:.2e} "
            f"(> {tolerance:.0e}): the run is not the model of this folder"
        )
    path = tmp.replace(folder / STREAM_FILE)
    entry = {
        "file": path.name,
        "sha256": sha256(path),
        "bytes": path.stat().st_size,
        "inputs": list(STREAM_INPUTS),
        "outputs": list(STREAM_OUTPUTS),
        "meaning": "imocap/train/stream.py: forward LSTM state carried between calls, backward over now + ahead",
        "check": {"max_abs_diff": diff, "what": "one call over a whole sequence vs model.onnx, ones and MC masks"},
    }
    card["stream"] = entry
    card_path.write_text(json.dumps(card, indent=2) + "\n")
    return entry
