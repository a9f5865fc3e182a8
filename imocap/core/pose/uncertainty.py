"""MC-dropout combination (thesis §7.5.6): M stochastic passes → mean pose, aleatoric and epistemic σ.

Each pass i gives a mean μ_i and an aleatoric σ_a,i (the network's own σ head, exp(logsig)). The
predictive distribution is the equal mixture of the M Gaussians N(μ_i, σ_a,i²), whose variance is
the **law of total variance**:

    σ²  = mean_i(σ_a,i²) + var_i(μ_i)       (var with 1/M, as eq. 7.7)
    σ_a = sqrt(mean_i σ_a,i²)                aleatoric part (data noise)
    σ_e = sqrt(var_i μ_i) = std_i μ_i        epistemic part (model uncertainty, eq. 7.7)

The thesis' eq. 7.8 writes σ² = σ^e + Σ σ^a², adding a standard deviation to a (summed, not
averaged) variance; we implement the law of total variance above instead, per component, so that
σ² = σ_a² + σ_e² holds exactly.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

#: A joint is flagged uncertain when any component of its total σ exceeds this, rad (0.30 rad ≈ 17°:
#: about 1.5× the thesis' worst group error (distal joints, MPJAE 11.5°) and 3× the tracking
#: joints' 6.1°; a σ above it means that joint's angle is not usable for a clinical read-out).
SIGMA_FLAG_RAD = 0.30


@dataclass
class McEstimate:
    """Combined MC-dropout prediction; every array has the shape of one pass's μ ([..., 45] or [..., 24, 3])."""

    mu: np.ndarray  # rad, mean of the passes' μ
    sigma_aleatoric: np.ndarray  # rad, sqrt(mean σ_a²)
    sigma_epistemic: np.ndarray  # rad, std of μ over the passes (1/M)

    @property
    def sigma_total(self) -> np.ndarray:
        """rad, sqrt(σ_a² + σ_e²) (law of total variance)."""
        return np.sqrt(self.sigma_aleatoric**2 + self.sigma_epistemic**2)


def combine(mu: np.ndarray, logsig: np.ndarray, axis: int = 0, scale: np.ndarray | None = None) -> McEstimate:
    """Combine M passes stacked along ``axis``: mu, logsig [..., M, ...] (rad, log rad) → McEstimate.

    M = 1 gives σ_e = 0 and σ_a = exp(logsig). scale: [45] factors of both σ parts per output component (a
    model's σ calibration, imocap/train/sigma_calibration.py; None: 1)."""
    mu = np.asarray(mu, dtype=np.float64)
    var_a = np.exp(2.0 * np.asarray(logsig, dtype=np.float64))
    k = 1.0 if scale is None else np.asarray(scale, dtype=np.float64)
    return McEstimate(
        mu=mu.mean(axis=axis),
        sigma_aleatoric=np.sqrt(var_a.mean(axis=axis)) * k,
        sigma_epistemic=mu.std(axis=axis) * k,
    )


def mc_dropout(
    run: Callable[[np.ndarray, bool], tuple[np.ndarray, np.ndarray]],
    x: np.ndarray,
    samples: int,
    keep: slice | None = None,
    scale: np.ndarray | None = None,
) -> McEstimate:
    """M-sample MC-dropout estimate of a batch of windows in ONE model call.

    run(x [B, T, 30], stochastic) → (mu, logsig) [B, T, 45]: the model; with ``stochastic`` it must
    draw an independent dropout mask per row (imocap.runtime.pose_model.PoseModel.mc_run).
    x: [N, T, 30] windows; samples: M ≥ 1 (M = 1 runs the deterministic model, σ_e = 0);
    keep: the window positions to combine (default all; the online scheduler keeps only the frames
    it emits); scale: the σ calibration (:func:`combine`). Returns an McEstimate with arrays [N, T_keep, 45];
    the call has B = N·M rows, sample-major per window.
    """
    x = np.asarray(x, dtype=np.float32)
    if samples < 1:
        raise ValueError(f"samples must be ≥ 1 (got {samples})")
    keep = slice(None) if keep is None else keep
    N, T = x.shape[:2]
    if samples == 1:
        mu, logsig = run(x, False)
        return combine(mu[:, None, keep], logsig[:, None, keep], axis=1, scale=scale)
    xr = np.repeat(x, samples, axis=0)  # [N·M, T, 30], rows of window n are n·M … n·M+M-1
    mu, logsig = run(xr, True)
    mu = np.asarray(mu).reshape(N, samples, T, -1)[:, :, keep]
    logsig = np.asarray(logsig).reshape(N, samples, T, -1)[:, :, keep]
    return combine(mu, logsig, axis=1, scale=scale)


#: run(x_now [B, h, 30], mask_now [B, h, H], x_ahead [B, F, 30], mask_ahead [B, F, H], h0, c0 [L, B, H])
#: → (mu, logsig [B, h, 45], h1, c1 [L, B, H]): the streaming graph (PoseModel.run_stream)
StreamRun = Callable[..., tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]
#: draw(B, T) → float32 [B, T, H] dropout mask scaled by 1/(1-p) (PoseModel.mask)
MaskDraw = Callable[[int, int], np.ndarray]
MASK_MODES = ("frame", "fixed")


@dataclass
class StreamState:
    """One subject's carried state: h and c of every layer and pass, and its fixed masks (``fixed`` mode)."""

    hc: np.ndarray  # float32 [2, L, M, H]
    mask: np.ndarray | None  # float32 [M, H] (masks "fixed"), else None


class McStream:
    """M-sample MC-dropout over the streaming graph (imocap/train/stream.py): each subject carries the
    forward-LSTM state of its M passes between calls.

    run: the streaming model; draw: its dropout masks; samples: M (1: deterministic, no masks); layers, hidden:
    L and H of the model; scale: its σ calibration (:func:`combine`). masks: ``frame`` draws a fresh mask per
    pass, frame and call, as in training (the mean
    of the passes then wobbles from frame to frame); ``fixed`` draws one mask per pass when a subject starts and
    keeps it (variational dropout, Gal & Ghahramani 2016): each pass is one smooth sub-network.
    """

    def __init__(
        self,
        run: StreamRun,
        draw: MaskDraw,
        samples: int,
        layers: int,
        hidden: int,
        masks: str = "fixed",
        scale: np.ndarray | None = None,
    ) -> None:
        if samples < 1:
            raise ValueError(f"samples must be ≥ 1 (got {samples})")
        if masks not in MASK_MODES:
            raise ValueError(f"masks {masks!r} is not one of {', '.join(MASK_MODES)}")
        self.run, self.draw, self.samples, self.layers, self.hidden, self.masks = (
            run, draw, samples, layers, hidden, masks
        )  # fmt: skip
        self.scale = scale

    def initial(self) -> StreamState:
        """The state of a subject before its first frame: zeros, and its masks in ``fixed`` mode."""
        M = self.samples
        fixed = self.draw(M, 1)[:, 0] if self.masks == "fixed" and M > 1 else None
        return StreamState(np.zeros((2, self.layers, M, self.hidden), np.float32), fixed)

    def _masks(self, states: list[StreamState], T: int) -> np.ndarray:
        """float32 [N·M, T, H] masks of a call's T frames."""
        N, M = len(states), self.samples
        if M == 1:
            return np.ones((N, T, self.hidden), np.float32)
        if self.masks == "frame":
            return self.draw(N * M, T)
        fixed = np.concatenate([s.mask for s in states])  # [N·M, H]
        return np.ascontiguousarray(np.broadcast_to(fixed[:, None, :], (N * M, T, self.hidden)))

    def __call__(
        self, x_now: np.ndarray, x_ahead: np.ndarray, states: list[StreamState]
    ) -> tuple[McEstimate, list[StreamState]]:
        """One model call for N subjects: x_now [N, h, 30] (frames to emit), x_ahead [N, F, 30] (look-ahead),
        their N states. Returns the McEstimate [N, h, 45] and the N states after x_now.
        Rows are subject-major (row n·M + m is pass m of subject n), as :func:`mc_dropout`'s."""
        M, L, H = self.samples, self.layers, self.hidden
        N, h = x_now.shape[:2]
        hc = np.stack([s.hc for s in states]).transpose(1, 2, 0, 3, 4).reshape(2, L, N * M, H)
        mu, logsig, h1, c1 = self.run(
            np.repeat(np.asarray(x_now, np.float32), M, axis=0),
            self._masks(states, h),
            np.repeat(np.asarray(x_ahead, np.float32), M, axis=0),
            self._masks(states, x_ahead.shape[1]),
            np.ascontiguousarray(hc[0]),
            np.ascontiguousarray(hc[1]),
        )
        est = combine(np.reshape(mu, (N, M, h, -1)), np.reshape(logsig, (N, M, h, -1)), axis=1, scale=self.scale)
        new = np.stack([h1, c1]).reshape(2, L, N, M, H).transpose(2, 0, 1, 3, 4)
        return est, [StreamState(np.ascontiguousarray(a), s.mask) for a, s in zip(new, states, strict=True)]


def uncertain_joints(sigma_total: np.ndarray, threshold: float = SIGMA_FLAG_RAD) -> np.ndarray:
    """bool [..., J]: joints with any component of total σ [..., J, 3] (rad) above ``threshold`` (rad)."""
    return (np.asarray(sigma_total) > threshold).any(axis=-1)


def joint_bits(mask: np.ndarray) -> np.ndarray:
    """uint32 [...]: bit j set where joint j of bool [..., J ≤ 32] is set (PoseFrame.uncertain_joints)."""
    m = np.asarray(mask, dtype=bool)
    w = (np.uint32(1) << np.arange(m.shape[-1], dtype=np.uint32)).astype(np.uint32)
    return (m.astype(np.uint32) * w).sum(axis=-1, dtype=np.uint64).astype(np.uint32)
