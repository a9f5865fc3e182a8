"""Calibration methods behind one signature, so the command line and the benchmark can pick one by name.

A method is ``calibrate(rec, seg, options) -> CalibrationResult``: rec the board Recording (protocols #1–#3),
seg its Segmentation, options the MethodOptions below. 'weak' (the five-learner ensemble's mean, §3.6.2) and
'baseline' (level rotation, 20-position, ellipsoid: :mod:`.baselines`) live here; other methods (the two-tier
model, imocap.train.calibration) are registered by the command line by module path.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from imocap.core.calibration.result import CalibrationResult
from imocap.core.calibration.segmentation import Segmentation
from imocap.core.calibration.uncertainty import ensemble_uncertainty
from imocap.core.calibration.weak_ensemble import Progress, WeakEnsemble, fit_weak_ensemble
from imocap.core.recording import Recording


@dataclass
class MethodOptions:
    """Options every method receives.

    seed: random draws (bootstrap); n_learners: weak learners per sensor; field_ut: local field intensity (µT,
    None: the recording's meta or the raw norm); progress: called with (fraction 0–1, message); positions: a
    second recording with ≥ 20 stable positions (the icosahedron) for the multi-position baselines, None:
    use the board recording's rests; ensemble: the weak ensemble if already fitted (methods that build on it
    reuse it instead of fitting again).
    """

    seed: int = 0
    n_learners: int = 5
    field_ut: float | None = None
    progress: Progress | None = None
    positions: Recording | None = None
    ensemble: WeakEnsemble | None = None


Method = Callable[[Recording, Segmentation, MethodOptions], CalibrationResult]


def weak_ensemble_of(rec: Recording, seg: Segmentation, options: MethodOptions) -> WeakEnsemble:
    """options.ensemble, or the ensemble fitted now (and kept in options for the next method)."""
    if options.ensemble is None:
        options.ensemble = fit_weak_ensemble(
            rec,
            seg,
            n_learners=options.n_learners,
            seed=options.seed,
            field_ut=options.field_ut,
            progress=options.progress,
        )
    return options.ensemble


def calibrate_weak(rec: Recording, seg: Segmentation, options: MethodOptions) -> CalibrationResult:
    """The weak ensemble's mean S and b, with its static/dynamic uncertainty (:mod:`.uncertainty`)."""
    ens = weak_ensemble_of(rec, seg, options)
    return CalibrationResult(
        method="weak",
        sensors=ens.mean(),
        uncertainty=ensemble_uncertainty(ens, rec, seg),
        provenance={"learners": ens.n_learners, "field_ut": ens.field_ut, "seed": options.seed},
    )
