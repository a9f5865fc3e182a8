"""Drop the frames of built sequences whose predicted joints are implausible (``imocap data build --prune-invalid``).

A frame is implausible when the shipped joint-limit discriminators (:mod:`imocap.core.limits.net`,
the thesis' check of its training set, §7.4.1) judge any of their joints invalid. Sequences are cut
at such frames; runs of valid frames shorter than ``min_frames`` are dropped too (too short to train
on). The counts per source go into the split's manifest entry under ``pruned``.

Note: the maps and nets are learned from the train split itself, so on train this only removes the
outliers the (smooth) nets reject; on other data it removes poses outside the learned range.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

#: poses [T, 24, 3] rad → bool [T], True where every checked joint is plausible.
Judge = Callable[[np.ndarray], np.ndarray]

#: Shortest run of valid frames kept (1 s at 60 Hz).
MIN_RUN_FRAMES = 60


def nets_judge() -> Judge:
    """The shipped discriminators as a :data:`Judge`."""
    from imocap.core.limits.net import LimitNets

    nets = LimitNets.load()
    return lambda poses: nets.valid_poses(poses).all(axis=1)


def valid_runs(valid: np.ndarray, min_frames: int = MIN_RUN_FRAMES) -> list[tuple[int, int]]:
    """[(start, stop), ...] of the runs of True in ``valid`` [T] that are at least ``min_frames`` long."""
    edges = np.diff(np.concatenate([[0], valid.astype(np.int8), [0]]))
    starts, stops = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
    return [(int(a), int(b)) for a, b in zip(starts, stops, strict=True) if b - a >= min_frames]


def prune_sequences(sequences: list, judge: Judge, min_frames: int = MIN_RUN_FRAMES) -> tuple[list, dict]:
    """(kept sequences, {source: {"frames", "invalid_frames", "dropped_frames"}}) of built Sequences.

    Each sequence is cut into its valid runs (named ``<name>#<k>`` when cut); ``dropped_frames``
    counts the invalid frames and those of runs shorter than ``min_frames``.
    """
    from imocap.core.dataset.build import Sequence

    kept, counts = [], {}
    for s in sequences:
        valid = judge(s.motion.joint_rotvec)
        runs = valid_runs(valid, min_frames)
        c = counts.setdefault(s.source, {"frames": 0, "invalid_frames": 0, "dropped_frames": 0})
        c["frames"] += len(valid)
        c["invalid_frames"] += int((~valid).sum())
        c["dropped_frames"] += len(valid) - sum(b - a for a, b in runs)
        if runs == [(0, len(valid))]:
            kept.append(s)
            continue
        for k, (a, b) in enumerate(runs):
            m = s.motion.slice(a, b)
            m.name = f"{s.motion.name}#{k}"
            kept.append(Sequence(m, s.q_world_from_sensor[a:b], s.q_aug[a:b], s.yaw_error[a:b], s.source, s.licence))
    return kept, counts
