"""Synthetic motions for the mocap tests (imported by the test modules)."""

from __future__ import annotations

import numpy as np

from imocap.core.body.motion import Motion
from imocap.core.body.skeleton import pelvis_height, rest_offsets


def smooth_motion(T: int = 240, rate_hz: float = 120.0, seed: int = 0, amp_deg: float = 40.0) -> Motion:
    """A smooth synthetic motion: every joint turns on sinusoids of 0.3–3 Hz about random axes."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) / rate_hz
    rv = np.zeros((T, 24, 3))
    for j in range(24):
        for _ in range(2):
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            f = rng.uniform(0.3, 3.0)
            rv[:, j] += (
                np.radians(amp_deg) * 0.5 * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))[:, None] * axis
            )
    root = np.stack(
        [0.3 * np.sin(2 * np.pi * 0.5 * t), pelvis_height() + 0.05 * np.sin(2 * np.pi * 2 * t), 1.2 * t], -1
    )
    return Motion("smooth", rate_hz, rv, root, rest_offsets(1.75))
