"""Fusion service configuration: the ``fusion`` section of the json5 file, then environment, then flags.

    fusion: {
      shard: "0/1",               // replica i of n: handles the sensors whose subject/sensor hashes to i
      subjects: ["*/*"],          // subscription: '<site>/<person>' patterns, '*' for any chunk
      filter: "ekf2",             // "ekf2" (adaptive, default) or "ekf1" (thesis baseline)
      params: null,               // JSON file of Ekf2Params fields to change (docs/fusion.md)
      calibration: null,          // triad calibration JSON, applied to batches ingest did not calibrate
      rate_hz: null,              // nominal rate of every sensor, Hz (null: from each stream's first time steps)
      state_dir: "~/.local/state/imocap/fusion",   // per-sensor checkpoints ("" or "none": no checkpoints)
      checkpoint_period_s: 1.0,   // how often changed states are saved (and at SIGTERM)
      resume_max_age_s: 60.0,     // a saved state older than this (wall clock) is not resumed
      resume_max_gap_s: 5.0,      // …nor one whose last sample is this much hub time before the next sample
      batch_wait_ms: 2.0,         // after the first message of a tick, wait this long for the other sensors
      max_block_samples: 2000,    // samples of one sensor in one filter call (a replayed backlog is split)
      cache_messages: 10000,      // recovery cache of each orientation publisher (messages)
    }

Environment: IMOCAP_FUSION_SHARD ("1/3"), IMOCAP_FUSION_SUBJECTS ("clinicA/*,demo/s01"),
IMOCAP_FUSION_FILTER, IMOCAP_FUSION_PARAMS, IMOCAP_FUSION_CALIBRATION, IMOCAP_FUSION_RATE_HZ,
IMOCAP_FUSION_STATE_DIR. The state directory defaults to ``$XDG_STATE_HOME/imocap/fusion``
(``~/.local/state/imocap/fusion``).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from imocap.bus import keys
from imocap.bus.config import ConfigError
from imocap.bus.layered import Layered
from imocap.bus.layered import default_state_dir as layered_state_dir
from imocap.bus.lossless import DEFAULT_CACHE
from imocap.core.fusion.params import DEFAULT, Ekf1Params, Ekf2Params
from imocap.core.fusion.sharding import owns

FILTERS = ("ekf2", "ekf1")

_KNOWN = {
    "shard",
    "subjects",
    "filter",
    "params",
    "calibration",
    "rate_hz",
    "state_dir",
    "checkpoint_period_s",
    "resume_max_age_s",
    "resume_max_gap_s",
    "batch_wait_ms",
    "max_block_samples",
    "cache_messages",
}


def default_state_dir(env: Mapping[str, str] | None = None) -> Path:
    """``$XDG_STATE_HOME/imocap/fusion``, or ``~/.local/state/imocap/fusion``."""
    return layered_state_dir("fusion", env)


@dataclass(frozen=True)
class FusionConfig:
    shard: tuple[int, int] = (0, 1)
    subjects: tuple[str, ...] = ("*/*",)
    filter: str = "ekf2"
    params: Ekf2Params = DEFAULT
    params_file: str | None = None
    calibration: str | None = None
    rate_hz: float | None = None
    state_dir: Path | None = None  # None: no checkpoints, no resume
    checkpoint_period_s: float = 1.0
    resume_max_age_s: float = 60.0
    resume_max_gap_s: float = 5.0
    batch_wait_ms: float = 2.0
    max_block_samples: int = 2000
    cache_messages: int = DEFAULT_CACHE
    source_file: str | None = None

    @property
    def shard_text(self) -> str:
        return f"{self.shard[0]}/{self.shard[1]}"

    def owns(self, subject: str, sensor: str) -> bool:
        """True if this replica handles ``subject/sensor`` (the stable hash of imocap.core.fusion.sharding)."""
        return owns(subject, sensor, self.shard)

    def subscriptions(self) -> list[str]:
        """Raw key expressions this replica subscribes to: per subject pattern, the bundles ingest writes and the
        per-sensor messages of earlier writers and recordings."""
        return [keys.pattern(kind, subject=s) for s in self.subjects for kind in ("raw_bundle", "raw")]

    @property
    def filter_id(self) -> str:
        """What OrientationBatch.filter carries: filter name and the imocap version, e.g. ``ekf2/0.1.0``."""
        import imocap

        return f"{self.filter}/{imocap.__version__}"


def _load_params(filter: str, path: str | None, where: str) -> Ekf2Params:
    base: Any = Ekf2Params() if filter == "ekf2" else Ekf1Params()
    if path:
        try:
            changes = json.loads(Path(path).read_text())
        except FileNotFoundError:
            raise ConfigError(f"{where}: fusion params file {path} does not exist") from None
        except json.JSONDecodeError as e:
            raise ConfigError(f"{where}: fusion params file {path} is not JSON ({e})") from None
        if not isinstance(changes, dict):
            raise ConfigError(f"{where}: fusion params file {path} must hold one JSON object of parameter names")
        try:
            base = base.replace(**changes)
        except (TypeError, ValueError) as e:
            raise ConfigError(f"{where}: fusion params file {path}: {e} (names and units: docs/fusion.md)") from None
    return base if isinstance(base, Ekf2Params) else base.to_ekf2()


def load_fusion_config(
    doc: Mapping[str, Any] | None = None,
    env: Mapping[str, str] | None = None,
    *,
    shard: str | None = None,
    subjects: str | None = None,
    filter: str | None = None,
    params: str | None = None,
    calibration: str | None = None,
    rate_hz: float | None = None,
    state_dir: str | None = None,
    resume_max_age_s: float | None = None,
    resume_max_gap_s: float | None = None,
    checkpoint_period_s: float | None = None,
    batch_wait_ms: float | None = None,
    source_file: str | None = None,
) -> FusionConfig:
    """Merge the file's ``fusion`` section, the environment and flags; raise ConfigError saying what to fix."""
    layers = Layered.of("fusion", doc, env, known=_KNOWN, source_file=source_file)
    where = layers.where

    shard_t = layers.shard(shard, "IMOCAP_FUSION_SHARD")

    subj_t = layers.subjects(subjects, "IMOCAP_FUSION_SUBJECTS")

    filt = layers.pick("filter", filter, "IMOCAP_FUSION_FILTER", "ekf2")
    if filt not in FILTERS:
        raise ConfigError(f"{where}: fusion filter {filt!r}: choose ekf2 or ekf1")
    params_file = layers.pick("params", params, "IMOCAP_FUSION_PARAMS")
    p = _load_params(filt, params_file, where)

    cal = layers.pick("calibration", calibration, "IMOCAP_FUSION_CALIBRATION")
    rate = rate_hz if rate_hz is not None else layers.pick("rate_hz", env_var="IMOCAP_FUSION_RATE_HZ")
    rate = None if rate in (None, "") else layers.positive("rate_hz", rate)

    sd_path = layers.state_dir(state_dir, "IMOCAP_FUSION_STATE_DIR", "fusion")

    cfg = FusionConfig(
        shard=shard_t,
        subjects=subj_t,
        filter=filt,
        params=p,
        params_file=params_file,
        calibration=cal,
        rate_hz=rate,
        state_dir=sd_path,
        checkpoint_period_s=layers.number("checkpoint_period_s", checkpoint_period_s, 1.0),
        resume_max_age_s=layers.number("resume_max_age_s", resume_max_age_s, 60.0, allow_zero=True),
        resume_max_gap_s=layers.number("resume_max_gap_s", resume_max_gap_s, 5.0, allow_zero=True),
        batch_wait_ms=layers.number("batch_wait_ms", batch_wait_ms, 2.0, allow_zero=True),
        max_block_samples=int(layers.number("max_block_samples", None, 2000)),
        cache_messages=int(layers.number("cache_messages", None, DEFAULT_CACHE)),
        source_file=source_file,
    )
    return cfg
