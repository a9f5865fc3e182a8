"""Numbers quoted in docs/simulation.md: synthesis speed, gyro-integration accuracy, indoor field spread.

Usage: .venv/bin/python bench/sim_stats.py [--minutes 10] [--rate 1000]

Uses an analytic whole-body motion (pelvis turning and walking forward, limbs swinging at several
frequencies, 60 Hz frames) so it runs without procedural motions or data files.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_INDEX
from imocap.core.body.motion import Motion
from imocap.core.body.skeleton import pelvis_height, rest_offsets
from imocap.core.sim import EarthField, synthesize_recording
from imocap.core.sim.magnetic import make_environment

#: (joint, amplitude rad, frequency Hz) of the limbs swinging in the analytic whole-body motion
LIMBS = (
    ("left_elbow", 0.8, 1.0),
    ("right_elbow", 0.7, 1.3),
    ("left_knee", 0.6, 1.2),
    ("right_knee", 0.6, 0.9),
    ("left_shoulder", 0.5, 0.8),
    ("right_shoulder", 0.5, 1.1),
    ("neck", 0.3, 0.4),
)


def analytic_motion(seconds: float, rate_hz: float = 60.0) -> Motion:
    """Everything moving at once; ~1.2 m/s forward, pelvis turning 0.05 rad/s, limbs at 0.4–1.3 Hz."""
    n = int(round(seconds * rate_hz)) + 2
    t = np.arange(n) / rate_hz
    rv = np.zeros((n, 24, 3))
    rv[:, 0] = np.stack([0.2 * np.sin(2 * np.pi * 0.5 * t), 0.05 * t, 0.1 * np.cos(2 * np.pi * 0.3 * t)], -1)
    for j, a, f in LIMBS:
        rv[:, JOINT_INDEX[j], 0] = a * np.sin(2 * np.pi * f * t + a)
    root = np.stack([0 * t, pelvis_height() + 0.02 * np.sin(2 * np.pi * 2 * t), 1.2 * t], -1)
    return Motion("analytic", rate_hz, rv, root, rest_offsets())


def gyro_integration_error_deg(seconds: float = 10.0, rate_hz: float = 1000.0) -> float:
    """Max over sensors of the orientation error after integrating ideal gyro signals (trapezoid + coning)."""
    rec = synthesize_recording(analytic_motion(seconds + 1), seconds, rate_hz, errors=False, joint_truth=False)
    w0, w1 = rec.gyr[:-1], rec.gyr[1:]
    dt = 1.0 / rate_hz
    steps = rot.from_rotvec(0.5 * (w0 + w1) * dt + np.cross(w0, w1) * dt * dt / 12.0)
    q = rec.q_world_from_sensor[0].copy()
    for k in range(steps.shape[0]):
        q = rot.mul(q, steps[k])
    return float(np.rad2deg(rot.angle_between(rot.normalize(q), rec.q_world_from_sensor[-1])).max())


def indoor_field_spread(seed: int = 3, length_m: float = 200.0) -> dict[float, tuple[float, ...]]:
    """Field norm percentiles (1, 50, 99) and extremes (µT) along a straight 'indoor' walk at three heights."""
    env = make_environment("indoor", 1.0, 1, seed=seed)
    y = np.arange(0.0, length_m, 0.02)
    out = {}
    for h in (0.3, 1.0, 1.6):
        pos = np.stack([0 * y + 0.3, y, 0 * y + h], -1)[:, None]
        norm = np.linalg.norm(env.field(pos, y, static_rate_hz=None)[:, 0], axis=-1)
        out[h] = (*np.percentile(norm, [1, 50, 99]), norm.min(), norm.max())
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="length of the timed synthesis (min)")
    ap.add_argument("--rate", type=float, default=1000.0, help="sample rate of the timed synthesis (Hz)")
    args = ap.parse_args()

    print(f"gyro integration, 10 s at 1 kHz, ideal signals: max error {gyro_integration_error_deg():.2e} deg")
    print(f"indoor field |B| (µT) along 200 m, Earth {EarthField().intensity_ut} µT: height p1 p50 p99 min max")
    for h, v in indoor_field_spread().items():
        print(f"  {h:.1f} m: " + " ".join(f"{x:.1f}" for x in v))
    seconds = args.minutes * 60.0
    motion = analytic_motion(seconds)
    for env in ("homogeneous", "indoor+magnet"):
        t0 = time.perf_counter()
        rec = synthesize_recording(motion, seconds, args.rate, seed=1, environment=env)
        dt = time.perf_counter() - t0
        print(
            f"synthesis {args.minutes:g} min × {len(rec.sensors)} sensors at {args.rate:g} Hz "
            f"({rec.n_samples} samples), errors on, {env}: {dt:.1f} s"
        )


if __name__ == "__main__":
    main()
