"""Post-hoc σ calibration of a pose model on the validation split: one factor per predicted joint.

The network's σ ranks its errors well (Spearman ≈ 0.7) but is too small: about 55 % of the errors fall within
1σ instead of 68.3 %. Recalibration (Kuleshov et al. 2018; for a Gaussian, "σ scaling") fixes the size
without touching the ranking: for each of the 15 predicted joints, the factor s_j is the 68.27 % quantile of
|y − μ| / σ over that joint's three exp-map components on the validation split, so that after σ ← s_j·σ (both
the aleatoric and the epistemic part) exactly 68.27 % of the validation components fall within 1σ. The thesis
does not recalibrate; its σ came out calibrated on AMASS, ours does not on 150 training minutes.

The factors are fitted with the serving engine (the online scheduler, ``engine``/``masks``/M as the service
runs it) on the validation split only — never on the test actors — and written into the model card
(``model.json``: ``sigma_calibration``), which every engine of imocap.runtime.pose_model applies.

    imocap train calibrate-sigma --model models/birae-6param [--data data_build/full/val.npz]
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from imocap.core.body.joints import JOINT_NAMES
from imocap.core.pose.features import MAJOR_JOINTS, N_OUTPUTS
from imocap.core.pose.online import OnlineScheduler, PoseFrames, WindowParams
from imocap.runtime.pose_model import PoseModel, engine, engine_kind

TARGET = 0.6827  # fraction of a Gaussian within ±1σ


def online_split(model: PoseModel, path: Path, window: WindowParams, kind: str, masks: str):
    """(mu [T, 45], sigma_total [T, 45], y [T, 45]) of every frame of a built split, uncalibrated, each of its
    sequences one subject of one online scheduler (all batched)."""
    d = np.load(path)
    q, y, sensors = d["q_world_from_sensor_aug"].astype(float), d["joint_rotvec"].astype(float), list(d["sensors"])
    starts, lens = d["seq_start"], d["seq_len"]
    sched = OnlineScheduler(engine(model, window.samples, kind, masks, calibrated=False), window)
    names = [f"val/{i:04d}" for i in range(len(starts))]
    for k, a, n in zip(names, starts, lens, strict=True):
        sched.push(k, np.arange(n), q[a : a + n], sensors)
    out = {k: [fr] for k, fr in sched.step().items()}
    for k in names:
        fr = sched.flush(k)
        if fr is not None:
            out.setdefault(k, []).append(fr)
    mus, sigs = [], []
    for k in names:
        fr = PoseFrames.concat(out[k])
        mus.append(fr.mu)
        sigs.append(np.sqrt(fr.sigma_aleatoric**2 + fr.sigma_epistemic**2))
    y45 = np.concatenate(
        [y[a : a + n][:, list(MAJOR_JOINTS)].reshape(n, -1) for a, n in zip(starts, lens, strict=True)]
    )
    return np.concatenate(mus), np.concatenate(sigs), y45


def fit_scale(mu: np.ndarray, sigma: np.ndarray, y: np.ndarray, target: float = TARGET) -> np.ndarray:
    """[45] factors: per joint (3 components each) the ``target`` quantile of |y − μ| / σ, arrays [T, 45]."""
    r = (np.abs(y - mu) / np.maximum(sigma, 1e-9)).reshape(len(y), -1, 3)  # [T, 15, 3]
    per_joint = np.quantile(r.transpose(1, 0, 2).reshape(r.shape[1], -1), target, axis=1)  # [15]
    return np.repeat(per_joint, 3)


def calibrate(model_dir: Path, data: Path, samples: int = 8, kind: str = "auto", masks: str = "fixed") -> dict:
    """Fit the σ factors of ``model_dir`` on ``data`` and write them into its model.json; returns the entry."""
    card_path = Path(model_dir) / "model.json"
    model = PoseModel.load(model_dir)
    window = WindowParams(hop=5, samples=samples)
    t0 = time.process_time()
    mu, sig, y = online_split(model, Path(data), window, kind, masks)
    scale = fit_scale(mu, sig, y)
    err = np.abs(y - mu)
    entry = {
        "scale": [round(float(v), 6) for v in scale],
        "per_joint": {JOINT_NAMES[j]: round(float(scale[3 * i]), 4) for i, j in enumerate(MAJOR_JOINTS)},
        "method": "per joint, the 68.27 % quantile of |y - mu| / sigma over its 3 exp-map components "
        "(imocap/train/sigma_calibration.py); applied to both the aleatoric and the epistemic sigma",
        "fitted_on": {"data": str(data), "frames": int(len(y)), "split": "validation (never the test actors)"},
        "engine": {
            "kind": engine_kind(model, kind),
            "masks": masks,
            "samples": samples,
            "past": window.past,
            "future": window.future,
            "hop": window.hop,
        },
        "within_1sigma_before": float(np.mean(err <= sig)),
        "within_1sigma_after": float(np.mean(err <= sig * scale)),
        "within_2sigma_before": float(np.mean(err <= 2 * sig)),
        "within_2sigma_after": float(np.mean(err <= 2 * sig * scale)),
        "cpu_s": round(time.process_time() - t0, 1),
    }
    assert scale.shape == (N_OUTPUTS,)
    card = json.loads(card_path.read_text())
    card["sigma_calibration"] = entry
    card_path.write_text(json.dumps(card, indent=2) + "\n")
    return entry
