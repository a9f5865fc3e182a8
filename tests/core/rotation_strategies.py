"""Hypothesis strategies shared by the rotation tests: unit quaternions and rotation vectors."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

_coord = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


@st.composite
def unit_quaternions(draw) -> np.ndarray:
    """A unit quaternion [4] drawn from a box, rejecting near-zero vectors (direction is uniform-ish)."""
    v = np.array(draw(st.lists(_coord, min_size=4, max_size=4)))
    n = np.linalg.norm(v)
    if n < 0.1:
        v = np.array([1.0, 0.0, 0.0, 0.0]) + v  # stays well away from zero
        n = np.linalg.norm(v)
    return v / n


@st.composite
def quaternion_batches(draw, max_dims: int = 2, max_side: int = 3) -> np.ndarray:
    """Unit quaternions with a random batch shape [..., 4] (0 to ``max_dims`` leading dims)."""
    shape = tuple(draw(st.lists(st.integers(1, max_side), min_size=0, max_size=max_dims)))
    seed = draw(st.integers(0, 2**32 - 1))
    q = np.random.default_rng(seed).normal(size=(*shape, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def rotvecs(max_angle: float = np.pi) -> st.SearchStrategy:
    """Rotation vectors [3] with angle below ``max_angle`` (rad)."""

    @st.composite
    def _draw(draw) -> np.ndarray:
        axis = np.array(draw(st.lists(_coord, min_size=3, max_size=3)))
        n = np.linalg.norm(axis)
        axis = np.array([0.0, 0.0, 1.0]) if n < 1e-3 else axis / n
        return axis * draw(st.floats(0.0, max_angle, exclude_max=True))

    return _draw()
