"""Train the per-joint joint-limit discriminators (thesis §6.5.2) and export them as numpy weights.

For each joint: balanced synthetic labels (:mod:`imocap.core.limits.labels`), one MLP
3 → tanh(h) → 1 per hidden size h in ``hidden`` and ensemble member (seeded), full-batch-shuffled
Adam on binary cross-entropy with balanced batches (the set is 50/50). The hidden size is the
smallest whose best member's val accuracy is within ``plateau`` of the best size's (the thesis
"performance plateau"); the joint ships the best val member of that size. Test-split accuracy,
false-valid and false-invalid rates (as fractions of the test set, Table 6.1) go in the report.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from imocap.core.body.joints import JOINT_NAMES
from imocap.core.limits.labels import balanced_labels
from imocap.core.limits.maps import LimitMaps
from imocap.core.limits.net import JointNet, LimitNets


@dataclass(frozen=True)
class LimitTrainParams:
    hidden: tuple[int, ...] = (4, 8, 16, 32)
    ensemble: int = 2  # members per hidden size (thesis: 20; fewer to fit 2 shared cores)
    samples: int = 20_000  # balanced labelled points per joint, before the 70/15/15 split
    epochs: int = 20
    batch: int = 512
    lr: float = 2e-2
    plateau: float = 0.005  # val-accuracy margin of the hidden-size choice
    seed: int = 0


def _fit(x: np.ndarray, y: np.ndarray, hidden: int, p: LimitTrainParams, seed: int) -> torch.nn.Sequential:
    g = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    net = torch.nn.Sequential(torch.nn.Linear(3, hidden), torch.nn.Tanh(), torch.nn.Linear(hidden, 1))
    opt = torch.optim.Adam(net.parameters(), lr=p.lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, p.epochs)
    xt = torch.as_tensor(x / np.pi, dtype=torch.float32)
    yt = torch.as_tensor(y, dtype=torch.float32)
    loss_fn = torch.nn.BCEWithLogitsLoss()
    for _ in range(p.epochs):
        for idx in torch.randperm(len(xt), generator=g).split(p.batch):
            opt.zero_grad()
            loss_fn(net(xt[idx])[:, 0], yt[idx]).backward()
            opt.step()
        sched.step()
    return net


def _to_numpy(net: torch.nn.Sequential) -> JointNet:
    l1, l2 = net[0], net[2]
    return JointNet(
        l1.weight.detach().numpy().T.copy(),
        l1.bias.detach().numpy().copy(),
        l2.weight.detach().numpy()[0].copy(),
        float(l2.bias.detach().numpy()[0]),
    )


def rates(pred: np.ndarray, y: np.ndarray) -> dict[str, float]:
    """Accuracy, false-valid and false-invalid rates (fractions of all points) of predictions vs labels."""
    return {
        "accuracy": float((pred == y).mean()),
        "false_valid": float((pred & ~y).mean()),
        "false_invalid": float((~pred & y).mean()),
    }


def train_joint(maps: LimitMaps, joint: int, p: LimitTrainParams) -> tuple[JointNet, dict]:
    """The shipped discriminator of one joint and its report (val accuracy per hidden size, test rates)."""
    labels = balanced_labels(maps, joint, p.samples, p.seed)
    xv, yv = labels.val
    best: dict[int, tuple[float, JointNet]] = {}
    for h in p.hidden:
        for member in range(p.ensemble):
            jn = _to_numpy(_fit(*labels.train, h, p, seed=p.seed * 1000 + joint * 100 + h * 10 + member))
            acc = float(((jn.logit(xv) > 0) == yv).mean())
            if h not in best or acc > best[h][0]:
                best[h] = (acc, jn)
    top = max(a for a, _ in best.values())
    chosen = min(h for h, (a, _) in best.items() if a >= top - p.plateau)
    net = best[chosen][1]
    xt, yt = labels.test
    report = {"hidden": chosen, "val_accuracy": {str(h): a for h, (a, _) in best.items()}}
    report.update(rates(net.logit(xt) > 0, yt))
    return net, report


def train_limits(
    maps: LimitMaps, joints: tuple[int, ...], p: LimitTrainParams, progress=None
) -> tuple[LimitNets, dict]:
    """Discriminators of ``joints`` and the per-joint report {name: {...}}."""
    nets, report = {}, {}
    for n, j in enumerate(joints):
        nets[j], report[JOINT_NAMES[j]] = train_joint(maps, j, p)
        if progress:
            progress(n + 1, len(joints), JOINT_NAMES[j], report[JOINT_NAMES[j]])
    return LimitNets(nets), report
