"""Synthetic sensor accelerations for the DIP-style baseline (DIP-IMU, Huang et al. 2018), from the body model.

The dataset builder stores orientations only; DIP's input also has each sensor's acceleration. We
synthesise it as DIP does from mocap: the sensor sites' positions by forward kinematics
(:func:`imocap.core.body.kinematics.forward_kinematics`, :func:`imocap.core.body.sites.sensor_poses`),
differentiated twice with the smoothing central difference of TransPose (Yi et al. 2021, who
synthesise DIP's inputs that way)::

    a_t = (p_{t-n} + p_{t+n} - 2 p_t) / (n Δt)²      n = SMOOTH_FRAMES (4 at 60 Hz)

The builder's arrays hold joint rotations but not the root's translation (nor each retargeted
variant's stature), so positions are relative to the root joint on the default body: the root's own
linear acceleration is missing, which DIP's root-relative normalisation (``a_s − a_root``, see
:func:`imocap.core.pose.features.dip_inputs`) removes anyway. Accelerations are free (no gravity),
in the ENU world of the sensor orientations, m/s².

Augmentation (the fine-tuning inputs): the world acceleration a sensor would report is its measured
one turned to the world by its own estimated orientation, so each sensor's orientation error (the
builder's augmented minus ideal orientation) rotates it; plus white noise and a constant bias per
sequence and sensor (:class:`AccelNoiseParams`), deterministic by generator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.kinematics import forward_kinematics
from imocap.core.body.motion import R_ENU_FROM_SMPL
from imocap.core.body.sites import DEFAULT_SITES, sensor_poses, site_by_name
from imocap.core.body.skeleton import rest_offsets

#: Half-width n (frames) of the smoothing second difference at 60 Hz (TransPose's n = 4).
SMOOTH_FRAMES = 4


@dataclass(frozen=True)
class AccelNoiseParams:
    """Sizes of the acceleration augmentation: noise_ms2: 1-σ white noise per axis and sample (m/s²);
    bias_ms2: 1-σ constant bias per sequence, sensor and axis (m/s²)."""

    noise_ms2: float = 0.2
    bias_ms2: float = 0.1


def second_difference(p: np.ndarray, rate_hz: float, n: int = SMOOTH_FRAMES) -> np.ndarray:
    """[T, ...] second time derivative of positions p [T, ...] sampled at ``rate_hz``.

    ``(p[t-n] + p[t+n] - 2 p[t]) / (n/rate)²`` where both neighbours exist; the first and last n
    frames repeat the nearest such value. n shrinks for sequences shorter than 2n+1 frames; fewer
    than 3 frames give zeros.
    """
    p = np.asarray(p, dtype=float)
    T = p.shape[0]
    n = min(n, (T - 1) // 2)
    if n < 1:
        return np.zeros_like(p)
    inner = (p[: T - 2 * n] + p[2 * n :] - 2.0 * p[n : T - n]) * (rate_hz / n) ** 2
    return np.concatenate([np.repeat(inner[:1], n, axis=0), inner, np.repeat(inner[-1:], n, axis=0)])


def sensor_accelerations(
    joint_rotvec: np.ndarray,
    rate_hz: float = 60.0,
    sensors=None,
    offsets: np.ndarray | None = None,
    n: int = SMOOTH_FRAMES,
) -> np.ndarray:
    """[T, S, 3] m/s² free accelerations (ENU) of the sensor sites, relative to the root joint's.

    joint_rotvec: [T, 24, 3] rad, parent-relative exp-maps (joint 0: the root in the SMPL world, as
    the builder stores them); sensors: site names (default the six of ``DEFAULT_SITES``, in order);
    offsets: [24, 3] m rest offsets (default the 1.75 m body); n: smoothing half-width in frames.
    """
    jr = np.asarray(joint_rotvec, dtype=float)
    if jr.ndim != 3 or jr.shape[1:] != (24, 3):
        raise ValueError(f"joint_rotvec must be [T, 24, 3], got {list(jr.shape)}")
    sites = DEFAULT_SITES if sensors is None else tuple(site_by_name(str(s)) for s in sensors)
    off = rest_offsets() if offsets is None else np.asarray(offsets, dtype=float)
    q_world, pos = forward_kinematics(rot.from_rotvec(jr), off)
    _, p_smpl = sensor_poses(q_world, pos, off, sites)  # [T, S, 3] m, SMPL world, root joint at 0
    return second_difference(p_smpl, rate_hz, n) @ R_ENU_FROM_SMPL.T


def augment_accelerations(
    acc: np.ndarray,
    q_world_from_sensor: np.ndarray,
    q_world_from_sensor_est: np.ndarray,
    rng: np.random.Generator,
    params: AccelNoiseParams = AccelNoiseParams(),
) -> np.ndarray:
    """[T, S, 3] m/s²: true world accelerations acc [T, S, 3] as sensors with estimated orientations
    q_world_from_sensor_est [T, S, 4] (true: q_world_from_sensor) report them in the world, plus
    white noise and one constant bias per sensor and axis."""
    acc = np.asarray(acc, dtype=float)
    q_err = rot.mul(rot.normalize(q_world_from_sensor_est), rot.conj(rot.normalize(q_world_from_sensor)))
    bias = rng.normal(0.0, params.bias_ms2, size=acc.shape[1:])
    return rot.rotate(q_err, acc) + bias + rng.normal(0.0, params.noise_ms2, size=acc.shape)
