"""Builders of the golden files: each returns the exact bytes of one file (see regenerate.py)."""

from __future__ import annotations

import io

import numpy as np

from imocap.core.mocap.bvh import format_bvh, motion_to_bvh
from imocap.core.motion import generate
from imocap.core.sim import synthesize_recording


def walk_bvh() -> bytes:
    """1 s of the procedural walk (seed 0, 30 Hz), written by our BVH writer at 6 decimals."""
    return format_bvh(motion_to_bvh(generate("walk", 1.0, rate_hz=30.0, seed=0)), 6).encode("ascii")


def arm_raise_imu() -> bytes:
    """0.5 s of six synthetic sensors (arm raise, seed 0, 100 Hz, all errors): signals only, float32 npz."""
    rec = synthesize_recording("arm_raise", 0.5, 100.0, seed=0, motion_rate_hz=60.0)
    buf = io.BytesIO()
    np.savez(
        buf,
        t_ns=rec.t_ns,
        acc=rec.acc.astype(np.float32),
        gyr=rec.gyr.astype(np.float32),
        mag=rec.mag.astype(np.float32),
        q=rec.q_world_from_sensor.astype(np.float32),
    )
    return buf.getvalue()


BUILDERS = {"walk_1s.bvh": walk_bvh, "arm_raise_imu.npz": arm_raise_imu}
