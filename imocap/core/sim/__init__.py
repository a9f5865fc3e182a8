"""Synthetic MIMU signals: motion → sensor kinematics → ideal signals → sensor errors, with ground truth.

``synthesize_recording`` is the entry point (see :mod:`imocap.core.sim.pipeline`); docs/simulation.md
describes the models, their parameters and sources.
"""

from imocap.core.sim.errors import ErrorConfig
from imocap.core.sim.magnetic import ApproachEvent, EarthField, MagneticEnvironment, make_environment
from imocap.core.sim.parts import Part, TriadSpec, get_part
from imocap.core.sim.pipeline import SynthError, synthesize_recording, truth_motion

__all__ = [
    "ApproachEvent",
    "EarthField",
    "ErrorConfig",
    "MagneticEnvironment",
    "Part",
    "SynthError",
    "TriadSpec",
    "get_part",
    "make_environment",
    "synthesize_recording",
    "truth_motion",
]
