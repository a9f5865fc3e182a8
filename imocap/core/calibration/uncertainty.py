"""Uncertainty of calibrated readings from the weak ensemble, static vs dynamic (thesis §3.6.3, Fig. 3.21–3.23).

Per sensor, triad and axis, a 1-σ in the triad's unit:

- epistemic: the spread of the K learners' calibrated outputs at each sample (the ensemble's counterpart of
  MC dropout, eq. 3.12), as an RMS over the static (rest) or the dynamic samples;
- aleatoric at rest: the variance of the calibrated readings inside each rest (the noise), pooled;
- in motion, in addition: the kinematic-constraint residual per axis, r²/3, where r is the norm residual —
  |x_i| minus the board mean of |x_j| for the gyro and accelerometer (eq. 3.6, 3.8: all sensors on a rigid
  board sense the same norm), |x| minus the field intensity for the magnetometer.

sigma_static = √(epistemic_static² + noise²), sigma_dynamic = √(epistemic_dynamic² + noise² + r²/3) (eq. 3.13's
sum of variances). The two-tier model (calib-B) learns these instead.
"""

from __future__ import annotations

import numpy as np

from imocap.core.calibration.segmentation import Segmentation
from imocap.core.calibration.weak_ensemble import TRIADS, WeakEnsemble
from imocap.core.recording import Recording


def dynamic_mask(seg: Segmentation, n_samples: int) -> np.ndarray:
    """[T] bool: samples of the turns and transitions (free falls excluded)."""
    mask = np.zeros(n_samples, dtype=bool)
    for s in seg.segments:
        if s.kind in ("turns", "transition"):
            mask[s.start : s.stop] = True
    return mask


def rest_mask(seg: Segmentation, n_samples: int) -> np.ndarray:
    """[T] bool: the rests' averaging windows."""
    mask = np.zeros(n_samples, dtype=bool)
    for r in seg.of_kind("rest"):
        mask[r.use[0] : r.use[1]] = True
    return mask


def ensemble_uncertainty(ens: WeakEnsemble, rec: Recording, seg: Segmentation) -> dict[str, dict[str, dict]]:
    """{sensor: {triad: {"sigma_static": [3], "sigma_dynamic": [3], "S_std": [3, 3], "b_std": [3]}}} (see above)."""
    static, dynamic = rest_mask(seg, rec.n_samples), dynamic_mask(seg, rec.n_samples)
    out: dict[str, dict[str, dict]] = {name: {} for name in ens.sensors}
    for t in TRIADS:
        y = getattr(rec, t)
        x = np.einsum("knij,ktnj->ktni", np.linalg.inv(ens.S[t]), y[None] - ens.b[t][:, None])  # [K, T, N, 3]
        epi = np.nanvar(x, axis=0)  # [T, N, 3]
        mean = np.nanmean(x, axis=0)
        noise = np.nanmean([np.nanvar(mean[r.use[0] : r.use[1]], axis=0) for r in seg.of_kind("rest")], axis=0)
        norm = np.linalg.norm(mean[dynamic], axis=-1)  # [D, N]
        ref = ens.field_ut if t == "mag" else np.nanmean(norm, axis=1, keepdims=True)
        r2 = np.nanmean((norm - ref) ** 2, axis=0)  # [N]
        s_static = np.sqrt(np.nanmean(epi[static], axis=0) + noise)
        s_dynamic = np.sqrt(np.nanmean(epi[dynamic], axis=0) + noise + r2[:, None] / 3.0)
        S_std, b_std = ens.spread(t)
        for s, name in enumerate(ens.sensors):
            out[name][t] = {
                "sigma_static": s_static[s].tolist(),
                "sigma_dynamic": s_dynamic[s].tolist(),
                "S_std": S_std[s].tolist(),
                "b_std": b_std[s].tolist(),
            }
    return out
