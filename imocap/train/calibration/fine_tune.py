"""Fine-tuning of one triad's two-tier net on a board's protocol data (thesis §3.7.4, §3.7.6).

Subsequences of 100 samples (shorter than 91 discarded) are split 70/20/10 into training, validation
and test; Adam (lr 1e-3, decayed ×0.9 every 1000 steps), batch 32, gradient norm clipped at 1; the
validation NLL decides early stopping and the best weights are kept. The thesis' 2000-epoch cap is
replaced by a step and time cap (``max_steps``, ``max_seconds``): seven sensors must calibrate within
five minutes on one CPU core.

Each step's loss is the sum of the triad's constraint NLLs (``constraints``):

- gyroscope: norm consistency on dynamic samples (3.6), zero rate at rest, the 2π of one full turn (3.5)
- accelerometer: norm consistency on dynamic samples (3.8), |a| = g at rest, a = 0 in free fall,
  consecutive stable positions agree through the gyro's rotation (3.7)
- magnetometer: the field is fixed in the world through the gyro's rotation (3.10), |m| = field at rest
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field

import numpy as np
import torch

from imocap.train.calibration import constraints as c
from imocap.train.calibration.problem import (
    DYNAMIC,
    FREE_FALL,
    STATIC,
    TURN,
    TriadProblem,
    chunks,
    span_weights,
    split_windows,
    windows,
)
from imocap.train.calibration.two_tier_net import DTYPE, TwoTierNet


@dataclass(frozen=True)
class FineTuneParams:
    """Training recipe of §3.7.6 with this project's caps.

    window / min_window: subsequence length and the shortest kept (samples); batch: subsequences per step;
    lr, lr_decay, lr_decay_steps: Adam's rate, ×lr_decay every lr_decay_steps; weak_lr: Adam's rate of the
    weak-learner layer (dimensionless S⁻¹ whose errors are ~1e-3: lr 1e-3 would move it by that per step);
    var_lr: Adam's rate of the variance head (its log-variance must travel from the start to static and
    dynamic levels within the step budget); clip: gradient-norm limit;
    max_steps, max_seconds: caps per triad (steps, CPU seconds of this process); val_every: steps between
    validations; patience: validations without a better one before stopping; hidden, dropout: LSTM size
    and dropout rate; n_learners: weak learners used; mag_lag_s: lag of the eq. 3.10 pairs (s);
    init: 'weak' (Ours-I) or 'random' (Model-II); keep_rotation: hold each weak learner's rotation (the
    gauge, which no constraint sees) at its initial value; seed: every random draw; threads: torch CPU threads.
    """

    window: int = 100
    min_window: int = 91
    batch: int = 32
    lr: float = 1e-4
    weak_lr: float = 3e-6
    var_lr: float = 1e-2
    lr_decay: float = 0.9
    lr_decay_steps: int = 1000
    clip: float = 1.0
    max_steps: int = 150
    max_seconds: float = 80.0
    val_every: int = 20
    patience: int = 8
    hidden: int = 16
    dropout: float = 0.2
    mag_lag_s: float = 0.1
    init: str = "weak"
    keep_rotation: bool = True
    seed: int = 0
    threads: int = 1


@dataclass
class FineTuneResult:
    """The trained net (best validation weights) and how training went."""

    net: TwoTierNet
    steps: int
    best_step: int
    best_val: float
    stop_reason: str
    wall_s: float
    cpu_s: float
    history: list[dict] = field(default_factory=list)


@dataclass
class Batch:
    """Gathered windows: y [N, B, L, 3] raw / full scale, valid [B, L], labels [B, L], R [N, B, L, 3, 3] or None."""

    y: torch.Tensor
    valid: torch.Tensor
    labels: torch.Tensor
    R: torch.Tensor | None


class BoardTensors:
    """A TriadProblem's arrays as tensors, and windows gathered from them (zero-padded to one length)."""

    def __init__(self, prob: TriadProblem):
        self.prob = prob
        self.y = torch.as_tensor(prob.raw / prob.full_scale, dtype=DTYPE)
        self.labels = torch.as_tensor(prob.labels)
        self.R = None if prob.R_world_from_sensor is None else torch.as_tensor(prob.R_world_from_sensor, dtype=DTYPE)

    def gather(self, win: np.ndarray, length: int) -> Batch:
        """win [B, 2] start/stop (stop − start ≤ length) → Batch of B windows padded to ``length``."""
        n, b = self.y.shape[0], len(win)
        idx = np.minimum(win[:, :1] + np.arange(length)[None], self.y.shape[1] - 1)  # [B, L]
        valid = torch.as_tensor(np.arange(length)[None] < (win[:, 1:] - win[:, :1]))
        it = torch.as_tensor(idx)
        y = self.y[:, it] * valid[None, :, :, None]
        R = None if self.R is None else self.R[:, it]
        labels = torch.where(valid, self.labels[it], -1)
        return Batch(y.reshape(n, b, length, 3), valid, labels, R)


def sample_terms(prob: TriadProblem, x, var, batch: Batch, lag: int) -> list[torch.Tensor]:
    """The per-sample constraint NLLs of the problem's triad on one batch (reference units)."""
    lab, valid = batch.labels, batch.valid
    dynamic = (lab == DYNAMIC) | (lab == TURN)
    static = lab == STATIC
    if prob.triad == "gyr":
        terms = [c.norm_consistency(x, var, dynamic), c.known_zero(x, var, static)]
    elif prob.triad == "acc":
        free_fall = lab == FREE_FALL
        terms = [
            c.norm_consistency(x, var, dynamic),
            c.known_norm(x, var, static, 1.0),
            c.known_zero(x, var, free_fall),
        ]
    else:
        terms = [c.rotation_consistency(x, var, batch.R, valid, lag), c.known_norm(x, var, static, 1.0)]
    return [t for t in terms if t is not None]


class Objective:
    """The loss of one triad: per-sample terms on windows plus the triad's whole-segment anchors."""

    def __init__(self, prob: TriadProblem, p: FineTuneParams):
        self.prob, self.p = prob, p
        self.data = BoardTensors(prob)
        self.lag = max(1, int(round(p.mag_lag_s / prob.dt_s)))
        self.scale = prob.full_scale / prob.reference
        self.turns = [self._turn_windows(*turn) for turn in prob.turns]
        firsts, seconds = zip(*prob.pairs, strict=True) if prob.pairs else ((), ())
        self.pair_windows = np.array([_middle(a, b, p.window) for a, b in (*firsts, *seconds)]).reshape(-1, 2)
        self.free_fall = _runs(prob.labels == FREE_FALL, p.window)

    def _turn_windows(self, start: float, stop: float, angle: float) -> tuple[np.ndarray, torch.Tensor, float]:
        """The chunks of one turn span, their per-sample integration weights [C, L] (s) and the angle."""
        first, w = span_weights(start, stop)
        win = chunks(first, first + len(w), self.p.window)
        weights = np.zeros((len(win), self.p.window))
        for i, (a, b) in enumerate(win):
            weights[i, : b - a] = w[a - first : b - first] * self.prob.dt_s
        return win, torch.as_tensor(weights, dtype=DTYPE), angle

    def outputs(self, net: TwoTierNet, batch: Batch, masks) -> tuple[torch.Tensor, torch.Tensor]:
        mu_n, log_var = net(batch.y, masks)
        return mu_n * self.scale, torch.exp(log_var)

    def window_loss(self, net: TwoTierNet, win: np.ndarray, gen, train: bool) -> torch.Tensor:
        batch = self.data.gather(win, self.p.window)
        x, var = self.outputs(net, batch, net.draw_masks(len(win), gen, train))
        terms = sample_terms(self.prob, x, var, batch, self.lag)
        return torch.stack(terms).sum()

    def anchor_loss(self, net: TwoTierNet, step: int, gen) -> torch.Tensor | None:
        """The whole-segment terms: one turn span per step (gyro), all position pairs (acc)."""
        if self.prob.triad == "gyr":
            win, weights, angle = self.turns[step % len(self.turns)]
            batch = self.data.gather(win, self.p.window)
            x, var = self.outputs(net, batch, net.draw_masks(len(win), gen, True))
            return c.full_turn(x, var, weights, angle)
        if self.prob.triad == "acc":
            batch = self.data.gather(self.pair_windows, self.p.window)
            x, var = self.outputs(net, batch, net.draw_masks(len(self.pair_windows), gen, True))
            return c.position_pairs(x, var, batch.R, batch.valid)
        return None

    def extra_windows(self) -> np.ndarray:
        """Windows added to every training batch: the free falls (accelerometer), else none."""
        return self.free_fall if self.prob.triad == "acc" else np.zeros((0, 2), dtype=int)


def _middle(start: int, stop: int, length: int) -> tuple[int, int]:
    """The middle ``length`` samples of [start, stop) (all of it when shorter)."""
    mid = (start + stop) // 2
    a = max(start, mid - length // 2)
    return a, min(stop, a + length)


def _runs(mask: np.ndarray, length: int) -> np.ndarray:
    """[R, 2] windows of at most ``length`` covering every run of True in mask [T]."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    pieces = [chunks(a, b, length) for a, b in edges.reshape(-1, 2)]
    return np.concatenate(pieces) if pieces else np.zeros((0, 2), dtype=int)


def initial_log_var(obj: Objective, net: TwoTierNet, win: np.ndarray) -> float:
    """The constant log-variance that minimises the (initialised) net's per-sample NLL on ``win``: the
    variance head's start (a grid search; the terms' own log-variance constants included)."""
    batch = obj.data.gather(win, obj.p.window)
    with torch.no_grad():
        x, _ = obj.outputs(net, batch, net.draw_masks(len(win), None, False))
        grid = np.arange(-30.0, 5.0, 0.25)
        losses = []
        for log_var in grid:
            var = torch.full_like(x[..., 0], float(np.exp(log_var)))
            losses.append(float(torch.stack(sample_terms(obj.prob, x, var, batch, obj.lag)).sum()))
    return float(grid[int(np.argmin(losses))])


def build_net(prob: TriadProblem, p: FineTuneParams, obj: Objective, train_win: np.ndarray) -> TwoTierNet:
    """The net initialised as Ours-I (weak learners) or Model-II (random), variance head matched to the data."""
    gen = torch.Generator().manual_seed(p.seed)
    net = TwoTierNet(prob.n_sensors, prob.n_learners, p.hidden, p.dropout, prob.reference / prob.full_scale)
    if p.init == "weak":
        net.init_from_weak(prob.weak_S_inv, prob.weak_b, prob.full_scale, 0.0, gen)
    elif p.init == "random":
        net.init_random(0.0, gen)
    else:
        raise ValueError(f"two-tier: init must be 'weak' (Ours-I) or 'random' (Model-II), not {p.init!r}")
    with torch.no_grad():
        net.b_var.fill_(initial_log_var(obj, net, train_win[: p.batch]))
    return net


def fine_tune(
    prob: TriadProblem, p: FineTuneParams = FineTuneParams(), progress: bool = False, on_validation=None
) -> FineTuneResult:
    """Train one triad's net for all sensors of the board; returns the best-validation net.

    progress: show a progress bar; on_validation(step, validation NLL): called after each validation."""
    torch.set_num_threads(p.threads)
    torch.manual_seed(p.seed)
    obj = Objective(prob, p)
    train_win, val_win, _ = split_windows(windows(prob.raw.shape[1], p.window, p.min_window), p.seed)
    net = build_net(prob, p, obj, train_win)
    opt = torch.optim.Adam(
        [
            {"params": net.weak_layer(), "lr0": p.weak_lr},
            {"params": net.fusion_layers(), "lr0": p.lr},
            {"params": net.variance_head(), "lr0": p.var_lr},
        ]
    )
    gen = torch.Generator().manual_seed(p.seed + 1)
    rng = np.random.default_rng(p.seed + 2)
    best = (math.inf, 0, copy.deepcopy(net.state_dict()))
    history, bad, reason, step = [], 0, "max_steps", 0
    t0, c0 = time.monotonic(), time.process_time()
    with _bar(prob.triad, p.max_steps, progress) as (bar, task):
        for step in range(1, p.max_steps + 1):
            for grp in opt.param_groups:
                grp["lr"] = grp["lr0"] * p.lr_decay ** (step / p.lr_decay_steps)
            pick = train_win[rng.choice(len(train_win), size=min(p.batch, len(train_win)), replace=False)]
            loss = obj.window_loss(net, np.concatenate([pick, obj.extra_windows()]), gen, True)
            anchor = obj.anchor_loss(net, step, gen)
            if anchor is not None:
                loss = loss + anchor
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(net.parameters(), p.clip)
            opt.step()
            if p.keep_rotation:
                net.keep_rotation()
            if step % p.val_every == 0 or step == p.max_steps:
                with torch.no_grad():
                    val = float(obj.window_loss(net, val_win, None, False))
                history.append({"step": step, "loss": float(loss.detach()), "val": val})
                if bar is not None:
                    bar.update(task, completed=step, loss=float(loss.detach()), val=val)
                if on_validation is not None:
                    on_validation(step, val)
                if val < best[0]:
                    best, bad = (val, step, copy.deepcopy(net.state_dict())), 0
                else:
                    bad += 1
                if bad >= p.patience:
                    reason = "early_stop"
                    break
                if time.process_time() - c0 > p.max_seconds:
                    reason = "max_seconds"
                    break
    net.load_state_dict(best[2])
    return FineTuneResult(net, step, best[1], best[0], reason, time.monotonic() - t0, time.process_time() - c0, history)


class _bar:
    """A rich progress bar (or nothing) as a context giving (progress, task)."""

    def __init__(self, name: str, total: int, enabled: bool):
        self.name, self.total, self.enabled = name, total, enabled

    def __enter__(self):
        if not self.enabled:
            return None, None
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        self.bar = Progress(
            TextColumn(f"[bold]two-tier {self.name}[/]"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("loss {task.fields[loss]:.3f} val {task.fields[val]:.3f}"),
            TimeElapsedColumn(),
            transient=False,
        )
        self.bar.__enter__()
        return self.bar, self.bar.add_task(self.name, total=self.total, loss=math.nan, val=math.nan)

    def __exit__(self, *exc):
        if self.enabled:
            self.bar.__exit__(*exc)
        return False
