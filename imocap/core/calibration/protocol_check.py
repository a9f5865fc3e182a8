"""Does a segmented board recording hold every protocol step the weak models need? (thesis §3.6.1)

A missing step raises :class:`ProtocolMissing` whose message names each missing step and what to record, so
a caller never writes a half calibration.
"""

from __future__ import annotations

import numpy as np

from imocap.core.calibration.segmentation import Segmentation

#: What each step needs, and the advice given when it is missing.
ADVICE = {
    "turns": (
        "protocol #1 (level turns): found {found} turn set(s) in {axes} distinct board orientation(s), need 3 "
        "orientations with non-coplanar axes. Put the board on a table on three different faces and turn it at "
        "least one full turn about the vertical on each, resting ~2 s before and after."
    ),
    "fall": (
        "protocol #2 (free fall): found no free-fall window (all sensors below 2 m/s² for ≥ 0.1 s). Drop the "
        "board, held by an elastic cord, for 0.2–0.3 s from shoulder height, resting ~2 s before; 5 times "
        "gives the 5 weak learners."
    ),
    "positions": (
        "protocol #3 (stable positions): found {found} rest(s) in distinct orientations, spread {spread:.2f} "
        "(need at least 6 orientations and a spread of 0.05: not only the faces of a box). Place the board in 6 "
        "or more orientations spread over the sphere, ~3 s still in each, turning it between them."
    ),
}


class ProtocolMissing(ValueError):
    """A protocol step is missing from a board recording; the message says which and what to do."""


def distinct_directions(directions: np.ndarray, min_angle_deg: float = 20.0) -> int:
    """How many of the unit vectors [P, 3] differ by more than min_angle_deg from all earlier kept ones."""
    kept: list[np.ndarray] = []
    cos = np.cos(np.deg2rad(min_angle_deg))
    for d in directions:
        if all(d @ k < cos for k in kept):
            kept.append(d)
    return len(kept)


def norm_fit_spread(directions: np.ndarray) -> float:
    """How well rest directions [P, 3] (unit) determine the accelerometer's norm fit: the smallest over the
    largest singular value of its design matrix [x², y², z², 2xy, 2xz, 2yz] (0: some S entry unobservable —
    the six faces of a box leave the off-diagonal terms free)."""
    if len(directions) < 6:
        return 0.0
    x, y, z = directions.T
    sv = np.linalg.svd(np.stack([x * x, y * y, z * z, 2 * x * y, 2 * x * z, 2 * y * z], axis=1), compute_uv=False)
    return float(sv[-1] / sv[0])


def rest_directions(acc: np.ndarray, seg: Segmentation) -> np.ndarray:
    """[P, 3] unit: the raw gravity direction of the first sensor at each rest. acc: [T, S, 3] raw m/s²."""
    means = np.array([acc[r.use[0] : r.use[1], 0].mean(axis=0) for r in seg.of_kind("rest")]).reshape(-1, 3)
    return means / np.linalg.norm(means, axis=-1, keepdims=True)


def missing_steps(acc: np.ndarray, seg: Segmentation) -> list[str]:
    """The advice (ADVICE) of every step missing from a segmented recording; empty when complete."""
    out = []
    turn_dirs = []
    for t in seg.of_kind("turns"):
        before, _ = seg.neighbours(t)
        turn_dirs.append(acc[before.use[0] : before.use[1], 0].mean(axis=0))
    turn_dirs = np.array(turn_dirs).reshape(-1, 3)
    unit = turn_dirs / np.maximum(np.linalg.norm(turn_dirs, axis=-1, keepdims=True), 1e-12)
    if len(unit) < 3 or np.linalg.svd(unit, compute_uv=False)[2] < 0.3:
        lines = unit * np.sign(unit @ unit[0])[:, None] if len(unit) else unit  # a turn axis is a line
        out.append(ADVICE["turns"].format(found=len(unit), axes=distinct_directions(lines)))
    if not seg.of_kind("fall"):
        out.append(ADVICE["fall"])
    dirs = rest_directions(acc, seg)
    n_dir, spread = distinct_directions(dirs), norm_fit_spread(dirs)
    if n_dir < 6 or spread < 0.05:
        out.append(ADVICE["positions"].format(found=n_dir, spread=spread))
    return out


def check_protocol(acc: np.ndarray, seg: Segmentation) -> None:
    """Raise ProtocolMissing naming every missing step (see missing_steps). acc: [T, S, 3] raw m/s²."""
    missing = missing_steps(acc, seg)
    if missing:
        raise ProtocolMissing("calibration: the recording lacks a protocol step:\n- " + "\n- ".join(missing))
