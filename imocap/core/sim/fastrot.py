"""Fast paths of two rotation kernels for the simulator's inner loops.

``np.cross`` copies and casts its inputs, which made it a third of the synthesis time; these write the
components out. They compute exactly what :func:`imocap.core.rotations.rotate` and ``np.cross`` compute
(tests/core/sim/test_fastrot.py holds them equal); use the readable versions everywhere else.
"""

from __future__ import annotations

import numpy as np


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b for [..., 3] arrays (broadcast). Returns [..., 3]."""
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx], axis=-1)


def rotate(q_a_from_b: np.ndarray, v_b: np.ndarray) -> np.ndarray:
    """v_a = q ⊗ [0, v_b] ⊗ q*, for q [..., 4] and v [..., 3] (broadcast). Returns [..., 3]."""
    w = q_a_from_b[..., :1]
    u = q_a_from_b[..., 1:]
    t = 2.0 * cross(u, v_b)
    return v_b + w * t + cross(u, t)
