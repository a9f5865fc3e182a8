"""Pose service configuration: the ``pose`` section of the json5 file, then environment, then flags.

    pose: {
      shard: "0/1",             // replica i of n: handles the subjects whose id hashes to i
      subjects: ["*/*"],        // subscription: '<site>/<person>' patterns, '*' for any chunk
      model: "models/birae-6param",   // model folder (model.onnx + model.json)
      samples: 8,               // M, MC-dropout passes per window (1: deterministic, no epistemic σ)
      hop: 5,                   // frames emitted per model call and subject (latency +hop/rate, cost ÷hop)
      past: 130,                // frames at or before an output frame in its window
      future: 30,               // frames after it (latency future/rate: 0.5 s at 60 Hz)
      threads: 1,               // onnxruntime intra-op threads
      seed: 0,                  // of the MC-dropout masks
      sigma_flag_rad: 0.30,     // a joint whose total σ exceeds this in a component is flagged uncertain
      idle_s: 2.0,              // a subject that sent nothing for this long is flushed and forgotten
      batch_wait_ms: 2.0,       // after the first message of a tick, wait this long for the other subjects
      engine: "auto",           // stream (carry the LSTM state), window (recompute the window), auto (stream if any)
      masks: "fixed",           // stream engine's MC-dropout masks: fixed per pass and subject, or fresh per frame
      mag_model: "none",        // magnetometer-free model for disturbed subjects, e.g. "models/birae-3param-rate"
      mag_enter_ms: 500,        // a subject's magnetometers disturbed this long without a break → mag_model
      mag_leave_s: 3.0,         // clear this long without a break → back to model
    }

Environment: IMOCAP_POSE_SHARD ("1/3"), IMOCAP_POSE_SUBJECTS ("clinicA/*,demo/s01"), IMOCAP_POSE_MODEL,
IMOCAP_POSE_SAMPLES, IMOCAP_POSE_HOP, IMOCAP_POSE_MAG_MODEL, IMOCAP_POSE_ENGINE, IMOCAP_POSE_MASKS.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from imocap.bus import keys
from imocap.bus.config import ConfigError
from imocap.bus.layered import Layered
from imocap.core.fusion.sharding import owns
from imocap.core.pose.mode import ModeParams
from imocap.core.pose.online import WindowParams
from imocap.core.pose.uncertainty import MASK_MODES, SIGMA_FLAG_RAD
from imocap.runtime.pose_model import DEFAULT_MODEL_DIR, ENGINES

_KNOWN = {
    "engine",
    "masks",
    "shard",
    "subjects",
    "model",
    "samples",
    "hop",
    "past",
    "future",
    "threads",
    "seed",
    "sigma_flag_rad",
    "idle_s",
    "batch_wait_ms",
    "mag_model",
    "mag_enter_ms",
    "mag_leave_s",
}

#: The "sensor" chunk hashed with the subject id to pick a replica (imocap.core.fusion.sharding).
SHARD_KEY = "pose"
#: The magnetometer-free model a subject switches to while its magnetometers are disturbed.


@dataclass(frozen=True)
class PoseConfig:
    shard: tuple[int, int] = (0, 1)
    subjects: tuple[str, ...] = ("*/*",)
    model: Path = DEFAULT_MODEL_DIR
    window: WindowParams = WindowParams(hop=5)
    threads: int = 1
    seed: int = 0
    idle_s: float = 2.0
    batch_wait_ms: float = 2.0
    source_file: str | None = None
    engine: str = "auto"  # runtime.pose_model.ENGINES
    masks: str = "fixed"  # uncertainty.MASK_MODES (stream engine)
    mag_model: Path | None = None  # None: no magnetometer-robust mode (the default: see services/pose/README.md)
    mag_switch: ModeParams = ModeParams()

    @property
    def shard_text(self) -> str:
        return f"{self.shard[0]}/{self.shard[1]}"

    def owns(self, subject: str) -> bool:
        """True if this replica handles ``subject`` (stable hash of ``<subject>/pose``)."""
        return owns(subject, SHARD_KEY, self.shard)

    def subscriptions(self) -> list[str]:
        return [keys.pattern("segments", subject=s) for s in self.subjects]


def load_pose_config(
    doc: Mapping[str, Any] | None = None,
    env: Mapping[str, str] | None = None,
    *,
    shard: str | None = None,
    subjects: str | None = None,
    model: str | None = None,
    samples: int | None = None,
    hop: int | None = None,
    past: int | None = None,
    future: int | None = None,
    threads: int | None = None,
    seed: int | None = None,
    sigma_flag_rad: float | None = None,
    idle_s: float | None = None,
    batch_wait_ms: float | None = None,
    source_file: str | None = None,
    mag_model: str | None = None,
) -> PoseConfig:
    """Merge the file's ``pose`` section, the environment and flags; ConfigError saying what to fix."""
    layers = Layered.of("pose", doc, env, known=_KNOWN, source_file=source_file)
    shard_t = layers.shard(shard, "IMOCAP_POSE_SHARD")
    subj_t = layers.subjects(subjects, "IMOCAP_POSE_SUBJECTS")
    model_p = Path(str(layers.pick("model", model, "IMOCAP_POSE_MODEL", str(DEFAULT_MODEL_DIR)))).expanduser()

    def env_int(name: str, flag: int | None, key: str, default: int, low: int = 1) -> int:
        v = flag if flag is not None else layers.env.get(name) or None
        return layers.integer(key, v, default, low=low)

    window = WindowParams(
        past=layers.integer("past", past, 130),
        future=layers.integer("future", future, 30, low=0),
        hop=env_int("IMOCAP_POSE_HOP", hop, "hop", 5),
        samples=env_int("IMOCAP_POSE_SAMPLES", samples, "samples", 8),
        sigma_flag_rad=layers.number("sigma_flag_rad", sigma_flag_rad, SIGMA_FLAG_RAD),
    )
    return PoseConfig(
        shard=shard_t,
        subjects=subj_t,
        model=model_p,
        window=window,
        threads=layers.integer("threads", threads, 1),
        seed=layers.integer("seed", seed, 0, low=0),
        idle_s=layers.number("idle_s", idle_s, 2.0),
        batch_wait_ms=layers.number("batch_wait_ms", batch_wait_ms, 2.0, allow_zero=True),
        source_file=source_file,
        **_engine_settings(layers),
        **_mag_settings(layers, mag_model),
    )


def _engine_settings(layers: Layered) -> dict:
    """engine (runtime.pose_model.ENGINES) and masks (uncertainty.MASK_MODES); ConfigError for another value."""
    out = {}
    for key, env, default, choices in (
        ("engine", "IMOCAP_POSE_ENGINE", "auto", ENGINES),
        ("masks", "IMOCAP_POSE_MASKS", "fixed", MASK_MODES),
    ):
        v = str(layers.pick(key, None, env, default))
        if v not in choices:
            raise ConfigError(f"pose: {key} {v!r} is not one of {', '.join(choices)}")
        out[key] = v
    return out


def _mag_settings(layers: Layered, mag_model: str | None) -> dict:
    """mag_model (a folder, or "none"/"off" for no magnetometer-robust mode) and the switch's hysteresis."""
    name = str(layers.pick("mag_model", mag_model, "IMOCAP_POSE_MAG_MODEL", "none"))
    switch = ModeParams(
        enter_ms=layers.number("mag_enter_ms", None, 500.0, allow_zero=True),
        leave_s=layers.number("mag_leave_s", None, 3.0, allow_zero=True),
    )
    off = name.strip().lower() in ("none", "off")
    return {"mag_model": None if off else Path(name).expanduser(), "mag_switch": switch}
