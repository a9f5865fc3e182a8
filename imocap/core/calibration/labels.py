"""A segmentation as per-sample labels and sample ranges (the two-tier model's view of a board recording)."""

from __future__ import annotations

import numpy as np

from imocap.core.calibration.segmentation import Segmentation
from imocap.core.calibration.weak_ensemble import turn_span

#: Label codes, the same as imocap.train.calibration.problem's.
STATIC, DYNAMIC, TURN, FREE_FALL = 0, 1, 2, 3


def segment_labels(seg: Segmentation, n_samples: int) -> np.ndarray:
    """[T] int: STATIC in rests, TURN in turn sets, FREE_FALL in the free-fall windows, DYNAMIC elsewhere."""
    out = np.full(n_samples, DYNAMIC, dtype=np.int64)
    for s in seg.segments:
        if s.kind == "rest":
            out[s.start : s.stop] = STATIC
        elif s.kind == "turns":
            out[s.start : s.stop] = TURN
        elif s.kind == "fall":
            out[s.use[0] : s.use[1]] = FREE_FALL
    return out


def turn_spans(seg: Segmentation) -> list[tuple[float, float]]:
    """[(start, stop)] fractional sample positions of each turn set's whole turns (2π·k, k = len(turn_ends))."""
    return [turn_span(seg, t) for t in seg.of_kind("turns")]


def position_pairs(seg: Segmentation) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """[((a0, a1), (b0, b1))]: averaging windows of consecutive rests with a turn or transition between them."""
    rests = seg.of_kind("rest")
    return [
        (rests[k].use, rests[k + 1].use)
        for k in range(len(rests) - 1)
        if seg.neighbours(rests[k])[1].kind in ("transition", "turns")
    ]
