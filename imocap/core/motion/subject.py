"""The simulated person: body size, tempo, amplitude and relaxed-standing posture, drawn from a seed.

Every segment of a session uses the same :class:`Subject`, so segments join at the same neutral
standing pose. Distributions (adults): stature N(1.72, 0.09) m clipped to 1.50–1.95 m; tempo and
amplitude factors N(1, 0.12) clipped to 0.75–1.3 (how fast and how far this person moves relative to
the nominal exercise); small individual differences in how the arms hang and how the trunk is held.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from imocap.core.body.skeleton import pelvis_height, rest_offsets


@dataclass(frozen=True)
class Subject:
    """height_m: stature (m); tempo: >1 moves faster; amplitude: >1 moves further (both unitless);
    arm_hang_deg: shoulder abduction of the relaxed arm (deg, + away from the body);
    elbow_rest_deg: relaxed elbow flexion (deg); trunk_lean_deg: habitual forward lean (deg);
    knee_rest_deg: relaxed knee flexion when standing (deg)."""

    height_m: float = 1.75
    tempo: float = 1.0
    amplitude: float = 1.0
    arm_hang_deg: float = 2.0
    elbow_rest_deg: float = 8.0
    trunk_lean_deg: float = 2.0
    knee_rest_deg: float = 3.0

    @property
    def offsets(self) -> np.ndarray:
        """[24, 3] m rest offsets of this body (``skeleton.rest_offsets``)."""
        return rest_offsets(self.height_m)

    @property
    def pelvis_height_m(self) -> float:
        """m, pelvis height above the floor in the rest T-pose (``skeleton.pelvis_height``)."""
        return pelvis_height(self.height_m)


def random_subject(rng: np.random.Generator, height_m: float | None = None) -> Subject:
    """A random adult (see module docstring); ``height_m`` fixes the stature instead of drawing it."""
    h = float(np.clip(rng.normal(1.72, 0.09), 1.50, 1.95)) if height_m is None else float(height_m)
    if not 0.5 <= h <= 2.5:
        raise ValueError(f"height_m {h} m is outside 0.5–2.5 m; give a stature in metres")

    def factor() -> float:
        return float(np.clip(rng.normal(1.0, 0.12), 0.75, 1.3))

    return Subject(
        height_m=h,
        tempo=factor(),
        amplitude=factor(),
        arm_hang_deg=float(rng.uniform(0.0, 5.0)),
        elbow_rest_deg=float(rng.uniform(4.0, 14.0)),
        trunk_lean_deg=float(rng.uniform(0.0, 4.0)),
        knee_rest_deg=float(rng.uniform(2.0, 5.0)),
    )
