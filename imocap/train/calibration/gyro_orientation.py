"""Each sensor's orientation integrated from its calibrated gyroscope: the rotations of eq. 3.7 and 3.10."""

from __future__ import annotations

import numpy as np

from imocap.core import rotations as rot


def integrate_orientation(omega: np.ndarray, dt_s: float) -> np.ndarray:
    """R_world_from_sensor [N, T, 3, 3] from calibrated rates omega [N, T, 3] (rad/s), identity at t = 0.

    Each step turns by the mean of the two samples' rates (midpoint rule) over dt_s; the world frame is
    the sensor's own frame at t = 0 (only rotations between samples are used).
    """
    n, t, _ = omega.shape
    mid = 0.5 * (omega[:, 1:] + omega[:, :-1])
    steps = rot.from_rotvec(mid * dt_s)  # [N, T-1, 4]
    q = np.empty((n, t, 4))
    q[:, 0] = rot.identity((n,))
    for k in range(1, t):
        q[:, k] = rot.mul(q[:, k - 1], steps[:, k - 1])
        if k % 256 == 0:
            q[:, k] = rot.normalize(q[:, k])
    return rot.to_matrix(q)
