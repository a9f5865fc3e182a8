"""``imocap calibrate run --method two-tier`` (Ours-I) and ``two-tier-ii`` (Model-II): a board recording in,
a calibration file's S, b and σ per triad out (the signature of :mod:`imocap.core.calibration.methods`).

Order (Fig. 3.8): the gyroscope first (its constraints need nothing else); its distilled calibration gives
every sensor's orientation track, which the accelerometer (eq. 3.7) and magnetometer (eq. 3.10) constraints
rotate by. Each triad's net is trained for all sensors at once, predicted with MC dropout over the whole
recording and distilled to S, b (:mod:`.distill`).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from imocap.core import rotations as rot
from imocap.core.calibration.gyro_integration import orientation_track
from imocap.core.calibration.labels import position_pairs, segment_labels, turn_spans
from imocap.core.calibration.methods import MethodOptions, weak_ensemble_of
from imocap.core.calibration.result import CalibrationResult
from imocap.core.calibration.segmentation import Segmentation
from imocap.core.calibration.triad import TRIADS, SensorCalibration, TriadCalibration
from imocap.core.calibration.weak_ensemble import GRAVITY, calibrate_triad
from imocap.core.recording import Recording
from imocap.core.sim.parts import get_part
from imocap.train.calibration.distill import DistilledTriad, distill
from imocap.train.calibration.fine_tune import FineTuneParams, FineTuneResult, fine_tune
from imocap.train.calibration.mc_dropout import predict
from imocap.train.calibration.problem import TriadProblem

#: The part assumed for the full-scale normalisation when a recording does not name one (meta['part']).
DEFAULT_PART = "icm20602"
#: MC-dropout passes at inference.
MC_PASSES = 20


def calibrate(rec: Recording, seg: Segmentation, options: MethodOptions) -> CalibrationResult:
    """Ours-I: the two-tier model initialised from the weak learners."""
    return calibrate_two_tier(rec, seg, options, FineTuneParams(seed=options.seed))


def calibrate_model_ii(rec: Recording, seg: Segmentation, options: MethodOptions) -> CalibrationResult:
    """Model-II (the ablation): the same net and training, every weight drawn at random."""
    return calibrate_two_tier(rec, seg, options, FineTuneParams(seed=options.seed, init="random"))


def calibrate_two_tier(
    rec: Recording, seg: Segmentation, options: MethodOptions, params: FineTuneParams
) -> CalibrationResult:
    """Train, predict and distil the gyroscope, then accelerometer and magnetometer nets of every sensor."""
    ens = weak_ensemble_of(rec, seg, options)
    report = options.progress or (lambda fraction, message: None)
    part, full_scale = full_scales(rec.meta)
    labels = segment_labels(seg, rec.n_samples)
    dt = 1.0 / rec.rate_hz
    turns = turn_targets(seg)
    references = {"gyr": 1.0, "acc": GRAVITY, "mag": float(ens.field_ut)}
    distilled: dict[str, DistilledTriad] = {}
    training: dict[str, dict] = {}
    R_world = None
    for i, triad in enumerate(("gyr", "acc", "mag")):
        S_inv, b = ens.inverse_arrays(triad)
        prob = TriadProblem(
            triad,
            getattr(rec, triad).transpose(1, 0, 2),
            full_scale[triad],
            dt,
            labels,
            S_inv,
            b,
            references[triad],
            turns,
            position_pairs(seg),
            R_world,
        )

        def on_step(step: int, val: float, i=i, triad=triad) -> None:
            report((i + step / params.max_steps) / 3.0, f"two-tier {triad}: step {step}, validation NLL {val:.3f}")

        result = fine_tune(prob, replace(params, seed=params.seed + i), on_validation=on_step)
        distilled[triad] = distill(prob.raw, labels, predict(result.net, prob, MC_PASSES, params.seed))
        training[triad] = _training_summary(result)
        if triad == "gyr":
            omega = calibrate_triad(distilled["gyr"].S, distilled["gyr"].b, rec.gyr)
            R_world = rot.to_matrix(orientation_track(omega, dt)).transpose(1, 0, 2, 3)
    report(1.0, "two-tier done")
    return _result(rec, distilled, training, params, part, ens.field_ut)


def turn_targets(seg: Segmentation) -> list[tuple[float, float, float]]:
    """[(start, stop, angle)]: each turn set's span of whole turns (fractional samples) and 2π × their count."""
    spans = zip(turn_spans(seg), seg.of_kind("turns"), strict=True)
    return [(a, b, 2.0 * math.pi * len(t.turn_ends)) for (a, b), t in spans]


def full_scales(meta: dict) -> tuple[str, dict[str, float]]:
    """(part name, {triad: full-scale reading}) from meta['part'] (a part's name or its JSON, as recordings
    carry it), else DEFAULT_PART's."""
    part = meta.get("part") or DEFAULT_PART
    if isinstance(part, dict):
        return str(part.get("name", "?")), {t: float(part[t]["count_max"]) * float(part[t]["lsb"]) for t in TRIADS}
    spec = get_part(str(part))
    return str(part), {t: spec.triad(t).full_scale for t in TRIADS}


def _training_summary(result: FineTuneResult) -> dict:
    return {
        "steps": result.steps,
        "best_step": result.best_step,
        "stop": result.stop_reason,
        "cpu_s": round(result.cpu_s, 1),
        "wall_s": round(result.wall_s, 1),
    }


def _result(rec, distilled, training, params: FineTuneParams, part: str, field_ut: float) -> CalibrationResult:
    sensors, uncertainty = {}, {}
    for n, name in enumerate(rec.sensors):
        sensors[name] = SensorCalibration(
            **{t: TriadCalibration(d.S[n], d.b[n]) for t, d in distilled.items()},
        )
        uncertainty[name] = {
            t: {"sigma_static": d.sigma_static[n].tolist(), "sigma_dynamic": d.sigma_dynamic[n].tolist()}
            for t, d in distilled.items()
        }
    method = "two-tier" if params.init == "weak" else "two-tier-ii"
    provenance = {
        "init": "weak learners (Ours-I)" if params.init == "weak" else "random (Model-II)",
        "full_scale_part": part,
        "field_ut": float(field_ut),
        "seed": params.seed,
        "mc_passes": MC_PASSES,
        "training": training,
    }
    return CalibrationResult(method=method, sensors=sensors, uncertainty=uncertainty, provenance=provenance)


def sigma_arrays(result: CalibrationResult, triad: str) -> tuple[np.ndarray, np.ndarray]:
    """[N, 3] static and dynamic 1-σ of one triad, in sensor order."""
    unc = [result.uncertainty[name][triad] for name in result.sensors]
    return np.array([u["sigma_static"] for u in unc]), np.array([u["sigma_dynamic"] for u in unc])
