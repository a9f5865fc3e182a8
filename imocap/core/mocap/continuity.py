"""Rotation sequences without jumps: quaternion sign continuity and continuous exponential maps.

Euler angles in mocap files can be unwrapped (−2443°) or wrapped (jumps of 360° at ±180°); once
turned into rotations both are the same rotation. Two representation jumps remain: q and −q, and
the exponential map's branch (a 181° turn is also a 179° turn the other way). These functions
pick, frame by frame, the representative nearest the previous frame, so that a sequence that
turns smoothly is smooth in its numbers too (interpolating or filtering them is then safe).
"""

from __future__ import annotations

import numpy as np

from imocap.core import rotations as rot


def continuous_quats(q: np.ndarray) -> np.ndarray:
    """[T, ..., 4] → [T, ..., 4]: the same rotations, signs flipped so consecutive frames have dot ≥ 0."""
    q = np.array(q, dtype=float)
    if q.shape[0] < 2:
        return q
    dots = np.sum(q[1:] * q[:-1], axis=-1)
    parity = np.cumsum(dots < 0, axis=0) % 2
    q[1:] *= np.where(parity[..., None] == 1, -1.0, 1.0)
    return q


def continuous_rotvec(q: np.ndarray) -> np.ndarray:
    """Exponential maps [T, ..., 3] (rad) of rotations [T, ..., 4], continuous along axis 0.

    Frame 0 takes the short-arc exp-map (angle ≤ π); every later frame takes, among the
    equivalent vectors (θ + 2πk)·û (k any integer, û the rotation axis), the one nearest the
    previous frame. A joint spinning through several turns gets |v| > π (``from_rotvec`` still
    gives its rotation).
    """
    base = rot.as_rotvec(q)
    T = base.shape[0]
    if T < 2:
        return base
    flat = base.reshape(T, -1, 3)
    # Joints whose angle stays well below π never need another branch.
    need = np.nonzero(np.max(np.linalg.norm(flat, axis=-1), axis=0) > 0.75 * np.pi)[0]
    if need.size == 0:
        return base
    out = flat.copy()
    v = flat[:, need]  # [T, N, 3]
    n = np.linalg.norm(v, axis=-1)  # [T, N]
    unit = v / np.maximum(n, 1e-300)[..., None]
    res = np.empty_like(v)
    prev = v[0]
    res[0] = prev
    two_pi = 2.0 * np.pi
    for t in range(1, T):
        u = unit[t]
        tiny = n[t] < 1e-9
        if np.any(tiny):  # identity: keep the previous axis, so a full turn stays on its line
            pn = np.linalg.norm(prev, axis=-1, keepdims=True)
            u = np.where(tiny[:, None], prev / np.maximum(pn, 1e-300), u)
        s = np.sum(prev * u, axis=-1)
        k = np.round((s - n[t]) / two_pi)
        prev = (n[t] + two_pi * k)[:, None] * u
        res[t] = prev
    out[:, need] = res
    return out.reshape(base.shape)
