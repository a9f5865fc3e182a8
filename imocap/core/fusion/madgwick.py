"""Madgwick's gradient-descent MARG filter (Madgwick 2010), the benchmark peer, in ENU.

Written from the paper's equations, in our conventions: the earth frame is ENU, so gravity is
``[0, 0, 1]`` and the reference field is ``b = [0, b_y, b_z]`` (north is +y; the paper's own
frame puts north on x). Per sample, with q = q_world_from_sensor:

    f_g = R(q)ᵀ [0, 0, 1] − â,   f_b = R(q)ᵀ b − m̂,   ∇ = J_gᵀ f_g + J_bᵀ f_b,
    q̇ = ½ q ⊗ [0, ω] − β ∇/|∇|,   q ← normalise(q + q̇ dt),

with b re-estimated every sample from the measured field turned into the earth frame,
``h = q ⊗ m̂ ⊗ q*``, ``b = [0, √(h_x² + h_y²), h_z]``. No gyro bias estimation (as in the paper).
As in BROAD's example code the filter starts from the orientation of the first accelerometer and
magnetometer sample (TRIAD), and β = 0.1 by default (BROAD's reference setting).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from imocap.core import rotations as rot


def triad(acc: np.ndarray, mag: np.ndarray) -> np.ndarray:
    """q_world_from_sensor [4] (ENU) from one accelerometer [3] and magnetometer [3] sample."""
    up = acc / np.linalg.norm(acc)
    east = np.cross(mag, up)
    east /= np.linalg.norm(east)
    north = np.cross(up, east)
    return rot.from_matrix(np.stack([east, north, up]))  # rows: world axes in sensor coordinates


@nb.njit(cache=True, nogil=True)
def _madgwick(q0, gyr, acc, mag, dt, beta, out):
    """One sensor: q0 [4] start, gyr/acc/mag [T, 3], out [T, 4]."""
    w, x, y, z = q0[0], q0[1], q0[2], q0[3]
    for t in range(gyr.shape[0]):
        gx, gy, gz = gyr[t, 0], gyr[t, 1], gyr[t, 2]
        # rate of change from the gyroscope: ½ q ⊗ [0, ω]
        dw = 0.5 * (-x * gx - y * gy - z * gz)
        dx = 0.5 * (w * gx + y * gz - z * gy)
        dy = 0.5 * (w * gy - x * gz + z * gx)
        dz = 0.5 * (w * gz + x * gy - y * gx)
        ax, ay, az = acc[t, 0], acc[t, 1], acc[t, 2]
        mx, my, mz = mag[t, 0], mag[t, 1], mag[t, 2]
        an = math.sqrt(ax * ax + ay * ay + az * az)
        mn = math.sqrt(mx * mx + my * my + mz * mz)
        if an > 0.0 and math.isfinite(an):
            ax, ay, az = ax / an, ay / an, az / an
            # gravity objective f_g = Rᵀ e_z − â and its Jacobian (rows over w, x, y, z)
            f0 = 2.0 * (x * z - w * y) - ax
            f1 = 2.0 * (w * x + y * z) - ay
            f2 = 1.0 - 2.0 * (x * x + y * y) - az
            g0 = -2.0 * y * f0 + 2.0 * x * f1
            g1 = 2.0 * z * f0 + 2.0 * w * f1 - 4.0 * x * f2
            g2 = -2.0 * w * f0 + 2.0 * z * f1 - 4.0 * y * f2
            g3 = 2.0 * x * f0 + 2.0 * y * f1
            if mn > 0.0 and math.isfinite(mn):
                mx, my, mz = mx / mn, my / mn, mz / mn
                # field in the earth frame h = q ⊗ m ⊗ q*, reference b = [0, |h_xy|, h_z]
                hx = (1 - 2 * (y * y + z * z)) * mx + 2 * (x * y - w * z) * my + 2 * (x * z + w * y) * mz
                hy = 2 * (x * y + w * z) * mx + (1 - 2 * (x * x + z * z)) * my + 2 * (y * z - w * x) * mz
                hz = 2 * (x * z - w * y) * mx + 2 * (y * z + w * x) * my + (1 - 2 * (x * x + y * y)) * mz
                by = math.sqrt(hx * hx + hy * hy)
                bz = hz
                # f_b = b_y R[1,:]ᵀ + b_z R[2,:]ᵀ − m̂
                e0 = by * 2 * (x * y + w * z) + bz * 2 * (x * z - w * y) - mx
                e1 = by * (1 - 2 * (x * x + z * z)) + bz * 2 * (y * z + w * x) - my
                e2 = by * 2 * (y * z - w * x) + bz * (1 - 2 * (x * x + y * y)) - mz
                # Jacobian rows ∂f_b,i/∂(w, x, y, z)
                g0 += e0 * (2 * by * z - 2 * bz * y) + e1 * (2 * bz * x) + e2 * (-2 * by * x)
                g1 += e0 * (2 * by * y + 2 * bz * z) + e1 * (-4 * by * x + 2 * bz * w) + e2 * (-2 * by * w - 4 * bz * x)
                g2 += e0 * (2 * by * x - 2 * bz * w) + e1 * (2 * bz * z) + e2 * (2 * by * z - 4 * bz * y)
                g3 += e0 * (2 * by * w + 2 * bz * x) + e1 * (-4 * by * z + 2 * bz * y) + e2 * (2 * by * y)
            gn = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2 + g3 * g3)
            if gn > 0.0:
                dw -= beta * g0 / gn
                dx -= beta * g1 / gn
                dy -= beta * g2 / gn
                dz -= beta * g3 / gn
        w, x, y, z = w + dw * dt, x + dx * dt, y + dy * dt, z + dz * dt
        n = math.sqrt(w * w + x * x + y * y + z * z)
        w, x, y, z = w / n, x / n, y / n, z / n
        out[t, 0], out[t, 1], out[t, 2], out[t, 3] = w, x, y, z


def madgwick(
    gyr: np.ndarray, acc: np.ndarray, mag: np.ndarray, rate_hz: float, beta: float = 0.1, q0: np.ndarray | None = None
) -> np.ndarray:
    """Madgwick MARG filter over one sensor's [T, 3] signals (rad/s, m/s², µT). Returns q [T, 4] ENU.

    q0: start orientation [4]; default: TRIAD of the first accelerometer and magnetometer sample.
    """
    gyr, acc, mag = (np.ascontiguousarray(np.asarray(v, dtype=np.float64)) for v in (gyr, acc, mag))
    if q0 is None:
        q0 = triad(acc[0], mag[0])
    out = np.empty((gyr.shape[0], 4))
    _madgwick(np.asarray(q0, dtype=np.float64), gyr, acc, mag, 1.0 / rate_hz, float(beta), out)
    return out
