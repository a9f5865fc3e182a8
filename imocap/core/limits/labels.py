"""Balanced synthetic valid/invalid labels of one joint's (s1, s2, τ) space (thesis §6.5.1–6.5.2).

Points are uniform in s1, s2, τ ∈ [−180°, 180°] and labelled by the look-up maps (eq. 6.6, tolerance
0). The valid region of a joint is often a tiny part of that cube (the knee: ~0.05 %), so instead of
rejection we draw the valid points uniformly *inside* the valid region (a bin with probability ∝ its
τ width, then uniform in the bin and in [τ_min, τ_max]): the same distribution as uniform points
that came out valid. Invalid points are uniform points the maps reject. We keep a 25 % valid /
75 % invalid sample, draw a balanced 50/50 subset of it, and split that 70/15/15 into train / val /
test. Deterministic for (maps, joint, n, seed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from imocap.core.limits.maps import LimitMaps

SPLIT_FRACTIONS = (0.70, 0.15, 0.15)


@dataclass
class LabelSet:
    """x [N, 3] rad (s1, s2, τ) and y [N] bool (valid) of each split."""

    train: tuple[np.ndarray, np.ndarray]
    val: tuple[np.ndarray, np.ndarray]
    test: tuple[np.ndarray, np.ndarray]


def _uniform_valid(maps: LimitMaps, joint: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """[n, 3] rad: points uniform over the joint's valid region of the maps (tolerance 0)."""
    m = maps.slot(joint)
    i, k = np.nonzero(maps.occupied[m])
    lo, hi = maps.tau_min_deg[m, i, k].astype(float), maps.tau_max_deg[m, i, k].astype(float)
    width = np.maximum(hi - lo, 1e-9)
    pick = rng.choice(len(i), n, p=width / width.sum())
    s1 = i[pick] - 180.0 + rng.uniform(0, 1, n)
    s2 = k[pick] - 180.0 + rng.uniform(0, 1, n)
    tau = lo[pick] + width[pick] * rng.uniform(0, 1, n)
    return np.radians(np.stack([s1, s2, tau], axis=1))


def _uniform_invalid(maps: LimitMaps, joint: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """[n, 3] rad: uniform points of [−π, π]³ that the maps reject (tolerance 0)."""
    parts, have = [], 0
    while have < n:
        x = rng.uniform(-np.pi, np.pi, (2 * n, 3))
        x = x[~maps.is_valid(joint, x[:, 0], x[:, 1], x[:, 2])]
        parts.append(x)
        have += len(x)
    return np.concatenate(parts)[:n]


def balanced_labels(maps: LimitMaps, joint: int, n: int = 20_000, seed: int = 0) -> LabelSet:
    """A balanced set of ``n`` labelled points (n/2 valid) of SMPL joint ``joint``, split 70/15/15."""
    rng = np.random.default_rng([seed, joint])
    half = n // 2
    pos = _uniform_valid(maps, joint, half, rng)  # the 25 % / 75 % sample ...
    neg = _uniform_invalid(maps, joint, 3 * half, rng)
    neg = neg[rng.choice(len(neg), half, replace=False)]  # ... and its balanced subset
    x = np.concatenate([pos, neg])
    y = np.concatenate([np.ones(half, bool), np.zeros(half, bool)])
    order = rng.permutation(len(x))
    x, y = x[order], y[order]
    a, b = (np.cumsum(SPLIT_FRACTIONS)[:2] * len(x)).astype(int)
    return LabelSet((x[:a], y[:a]), (x[a:b], y[a:b]), (x[b:], y[b:]))
