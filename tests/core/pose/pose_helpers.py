"""Shared helpers of the pose tests: smooth synthetic segment orientations and a stand-in model."""

from __future__ import annotations

import numpy as np

from imocap.core import rotations as rot
from imocap.core.pose.uncertainty import McEstimate

SENSORS = ["left_wrist", "right_wrist", "left_lower_leg", "right_lower_leg", "head", "pelvis"]


def segment_motion(T: int, seed: int = 0, rate_hz: float = 60.0) -> np.ndarray:
    """[T, 6, 4] smooth q_world_from_segment of the six sensors (sinusoidal rotation vectors)."""
    rng = np.random.default_rng(seed)
    t = np.arange(T)[:, None, None] / rate_hz
    amp = rng.uniform(0.2, 1.0, (1, 6, 3))
    freq = rng.uniform(0.2, 1.5, (1, 6, 3))
    ph = rng.uniform(0, 2 * np.pi, (1, 6, 3))
    return rot.from_rotvec(amp * np.sin(2 * np.pi * freq * t + ph))


def fake_estimate(x: np.ndarray, keep: slice = slice(None)) -> McEstimate:
    """A stand-in for the model, row by row: μ[..., :30] is the frame's own input (so an output frame
    shows which input frame it came from), μ[..., 30:] depends on the whole window both ways (like
    the BiLSTM: a different window gives a different value); σ_a 0.1, σ_e 0.02."""
    x = np.asarray(x, dtype=np.float64)
    f = np.cumsum(x[..., :15], axis=1)
    b = np.cumsum(x[:, ::-1, :15], axis=1)[:, ::-1]
    mu = np.concatenate([x, 0.01 * (f + b)], axis=-1)[:, keep]
    return McEstimate(mu, np.full_like(mu, 0.1), np.full_like(mu, 0.02))
