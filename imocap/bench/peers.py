"""Filters compared in the fusion benchmarks, each as ``f(gyr, acc, mag, rate_hz) -> q [T, 4]`` (ENU).

- ``ekf2``: ours (imocap.core.fusion), default parameters.
- ``ekf1``: the thesis' baseline, our implementation (Ekf1Params defaults).
- ``vqf9d``: VQF (Laidig & Seel 2022, PyPI ``vqf`` 2.1.2), the C++ ``VQF`` class with default
  parameters, ``quat9D`` output (its earth frame is ENU, like BROAD's ground truth).
- ``madgwick``: Madgwick's MARG filter, β = 0.1, our implementation (imocap.core.fusion.madgwick).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from imocap.core.fusion.madgwick import madgwick
from imocap.core.fusion.run import run_filter


def ekf2(gyr, acc, mag, rate_hz):
    return run_filter(acc, gyr, mag, rate_hz, filter="ekf2").q_world_from_sensor


def ekf1(gyr, acc, mag, rate_hz):
    return run_filter(acc, gyr, mag, rate_hz, filter="ekf1").q_world_from_sensor


def vqf9d(gyr, acc, mag, rate_hz):
    from vqf import VQF  # dev dependency; imported here so the package works without it

    v = VQF(1.0 / rate_hz)
    out = v.updateBatch(*(np.ascontiguousarray(x, dtype=np.float64) for x in (gyr, acc, mag)))
    return out["quat9D"]


def madgwick_01(gyr, acc, mag, rate_hz):
    return madgwick(gyr, acc, mag, rate_hz, beta=0.1)


PEERS: dict[str, Callable] = {"ekf2": ekf2, "ekf1": ekf1, "vqf9d": vqf9d, "madgwick": madgwick_01}
LABELS = {"ekf2": "EKF#2 (ours)", "ekf1": "EKF#1", "vqf9d": "VQF 9D", "madgwick": "Madgwick β=0.1"}
