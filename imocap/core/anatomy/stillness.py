"""Is the subject still? Mean orientation, spread and angular rate of orientation windows.

Used by the calibrations (reject motion during the I-pose, find the first still window) and by the
tracker's stale logic. All inputs are orientations ``q_world_from_sensor`` [T, S, 4].
"""

from __future__ import annotations

import numpy as np

from imocap.core import rotations as rot


def mean_orientation(q: np.ndarray) -> np.ndarray:
    """Chordal L2 mean of rotations q [T, ..., 4] over axis 0 → [..., 4] (w ≥ 0).

    The eigenvector of Σ q qᵀ with the largest eigenvalue (Markley 2007): sign-free, exact for
    identical inputs.
    """
    q = np.asarray(q, dtype=float)
    M = np.einsum("t...i,t...j->...ij", q, q)
    _, vec = np.linalg.eigh(M)
    return rot.canonical(vec[..., :, -1])


def spread_deg(q: np.ndarray, mean: np.ndarray | None = None) -> np.ndarray:
    """How far q [T, ..., 4] moved (deg) → [...]: the largest angle from the sample farthest from the
    mean [..., 4] (computed when None) to any other — the diameter of the set within a factor ≤ 2,
    exact for motion along one arc."""
    q = np.asarray(q, dtype=float)
    mean = mean_orientation(q) if mean is None else mean
    far = np.argmax(rot.angle_between(q, mean[None]), axis=0)
    q_far = np.take_along_axis(q, far[None, ..., None], axis=0)
    return np.rad2deg(rot.angle_between(q, q_far)).max(axis=0)


def angular_rate(q: np.ndarray, t_ns: np.ndarray) -> np.ndarray:
    """|ω| (rad/s) between consecutive orientations q [T, ..., 4] at t_ns [T] → [T, ...] (first = second).

    Heading offsets of the earth frame cancel (ω is a body rate), so this works on fusion output.
    """
    q = np.asarray(q, dtype=float)
    if q.shape[0] < 2:
        return np.zeros(q.shape[:-1])
    dt = np.diff(np.asarray(t_ns, dtype=np.int64)).astype(float) * 1e-9
    dt = dt.reshape((-1,) + (1,) * (q.ndim - 2))
    w = rot.angle_between(q[1:], q[:-1]) / np.maximum(dt, 1e-9)
    return np.concatenate([w[:1], w], axis=0)


def find_still_window(
    q: np.ndarray, t_ns: np.ndarray, min_s: float = 1.0, max_rate: float = 0.05, max_s: float = 1.5
) -> tuple[int, int] | None:
    """Frame range [start, stop) of the first stretch of at least ``min_s`` s in which every sensor turns
    slower than ``max_rate`` rad/s (averaged over 0.2 s; and no orientation is NaN). Of a longer stretch
    the ``max_s`` s that move least are returned (a just-started filter still converging, or slow sway
    after the pose, are left out). None when there is no such stretch.

    q: [T, S, 4]; t_ns: [T] int64.
    """
    q = np.asarray(q, dtype=float)
    t = np.asarray(t_ns, dtype=np.int64)
    finite = np.all(np.isfinite(q), axis=(-1, -2))
    qq = np.where(finite[:, None, None], q, rot.IDENTITY)
    rate = angular_rate(qq, t)
    if len(t) > 2:  # moving average over ~0.2 s: single noisy steps do not break a still stretch
        dt = float(np.median(np.diff(t))) * 1e-9
        n = max(1, int(round(0.2 / max(dt, 1e-6))))
        kernel = np.ones(n) / n
        rate = np.apply_along_axis(lambda r: np.convolve(r, kernel, mode="same"), 0, rate)
    still = finite & np.all(rate < max_rate, axis=-1)
    # rate k is between k-1 and k: a still sample needs its own and the next step still
    still[:-1] &= still[1:]
    start = None
    for k in range(len(still) + 1):
        if k < len(still) and still[k]:
            start = k if start is None else start
            continue
        if start is not None:
            if (t[k - 1] - t[start]) * 1e-9 >= min_s:
                return _stillest(q, t, start, k, max_s)
            start = None
    return None


def _stillest(q: np.ndarray, t: np.ndarray, start: int, stop: int, max_s: float) -> tuple[int, int]:
    """The sub-range of [start, stop) lasting max_s (or all of it) whose largest sensor spread is least."""
    if (t[stop - 1] - t[start]) * 1e-9 <= max_s:
        return start, stop
    n = int(np.searchsorted(t, t[start] + int(max_s * 1e9), side="right")) - start
    step = max(1, int(np.searchsorted(t, t[start] + 100_000_000)) - start)  # candidates every 0.1 s
    best, best_spread = (stop - n, stop), np.inf
    for a in range(start, stop - n + 1, step):
        sp = float(spread_deg(q[a : a + n]).max())
        if sp < best_spread:
            best, best_spread = (a, a + n), sp
    return best
