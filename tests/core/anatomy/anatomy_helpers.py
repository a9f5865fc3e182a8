"""Shared synthetic data for the anatomy tests: noiseless recordings with known mountings (cached)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.sites import DEFAULT_SITES
from imocap.core.motion import generate, session
from imocap.core.motion.subject import Subject
from imocap.core.sim.pipeline import synthesize_recording

RATE = 30.0


def random_rotations(rng: np.random.Generator, n: int, max_deg: float) -> np.ndarray:
    """[n, 4] rotations about random axes by angles uniform in [0.5·max, max] deg."""
    ax = rng.normal(size=(n, 3))
    ax /= np.linalg.norm(ax, axis=1, keepdims=True)
    return rot.from_rotvec(ax * np.deg2rad(rng.uniform(0.5 * max_deg, max_deg, (n, 1))))


def mounted_sites(mounts: np.ndarray):
    return tuple(s.mounted(q_segment_from_sensor=m) for s, m in zip(DEFAULT_SITES, mounts, strict=True))


@lru_cache(maxsize=8)
def functional_recording(seed: int, heading_deg: float = 30.0):
    """(motion, recording, mounts [6, 4], subject): the §5.5.1 sequence, 22 s at 30 Hz, noiseless,
    random mountings of 15–30° about random axes."""
    rng = np.random.default_rng(seed)
    mounts = random_rotations(rng, 6, 30.0)
    m = generate("functional_calibration", 22, rate_hz=RATE, seed=seed)
    rec = synthesize_recording(
        m, None, RATE, seed=seed, errors=False, joint_truth=False, sites=mounted_sites(mounts), heading_deg=heading_deg
    )
    return m, rec, mounts, Subject(**m.meta["subject"])


@lru_cache(maxsize=4)
def rest_walk_recording(seed: int = 2):
    """(motion, recording, subject): I-pose, walk, rest, walk, rest (26 s at 30 Hz, noiseless)."""
    m = session([("i_pose", 2.0), ("walk", 8.0), ("rest", 4.0), ("walk", 8.0), ("rest", 4.0)], rate_hz=RATE, seed=seed)
    rec = synthesize_recording(m, None, RATE, seed=seed, errors=False, joint_truth=False)
    return m, rec, Subject(**m.meta["subject"])


def window(motion, name: str, occurrence: int = 0) -> tuple[int, int]:
    hits = [(s["start"], s["stop"]) for s in motion.meta["segments"] if s["name"] == name]
    return hits[occurrence]
