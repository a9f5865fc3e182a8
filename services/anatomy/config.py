"""Anatomy service configuration: the ``anatomy`` section of the json5 file, then environment, then flags.

    anatomy: {
      shard: "0/1",               // replica i of n: handles the subjects whose id hashes to i
      subjects: ["*/*"],          // subscription: '<site>/<person>' patterns, '*' for any chunk
      rate_hz: 60.0,              // segment frame rate, Hz (30–120)
      state_dir: "~/.local/state/imocap/anatomy",  // accepted calibrations per subject ("none": keep none)
      auto_calibrate: true,       // calibrate a subject with no stored calibration from its first still I-pose
      still_s: 1.5,               // length of the still window taken as the I-pose, s
      stale_after_s: 0.1,         // a sensor silent this long (hub time) is flagged stale in the frames
      max_wait_ms: 50.0,          // publish at least this often while sensors are behind, ms
    }

Environment: IMOCAP_ANATOMY_SHARD, IMOCAP_ANATOMY_SUBJECTS, IMOCAP_ANATOMY_STATE_DIR (empty: none),
IMOCAP_ANATOMY_AUTO_CALIBRATE (true/false).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from imocap.bus import keys
from imocap.bus.config import ConfigError
from imocap.bus.layered import Layered
from imocap.core.fusion.sharding import shard_of

_KNOWN = {"shard", "subjects", "rate_hz", "state_dir", "auto_calibrate", "still_s", "stale_after_s", "max_wait_ms"}


@dataclass(frozen=True)
class AnatomyConfig:
    shard: tuple[int, int] = (0, 1)
    subjects: tuple[str, ...] = ("*/*",)
    rate_hz: float = 60.0
    state_dir: Path | None = None  # None: calibrations are not kept across restarts
    auto_calibrate: bool = True
    still_s: float = 1.5
    stale_after_s: float = 0.1
    max_wait_ms: float = 50.0
    source_file: str | None = None

    @property
    def shard_text(self) -> str:
        return f"{self.shard[0]}/{self.shard[1]}"

    def owns(self, subject: str) -> bool:
        """True if this replica handles ``subject`` (the stable hash fusion uses, over the subject alone)."""
        return shard_of(subject, "anatomy", self.shard[1]) == self.shard[0]

    def subscriptions(self) -> list[str]:
        """Orientation key expressions this replica subscribes to: per subject pattern, fusion's bundles and the
        per-sensor messages of earlier writers and recordings."""
        return [keys.pattern(kind, subject=s) for s in self.subjects for kind in ("orientation_bundle", "orientation")]

    def calibrate_keys(self) -> list[str]:
        """The calibration queryables' key expressions, one per subject pattern."""
        return [keys.pattern("anatomy_calibrate", subject=s) for s in self.subjects]


def load_anatomy_config(
    doc: Mapping[str, Any] | None = None,
    env: Mapping[str, str] | None = None,
    *,
    shard: str | None = None,
    subjects: str | None = None,
    rate_hz: float | None = None,
    state_dir: str | None = None,
    auto_calibrate: bool | None = None,
    still_s: float | None = None,
    source_file: str | None = None,
) -> AnatomyConfig:
    """Merge the file's ``anatomy`` section, the environment and flags; raise ConfigError saying what to fix."""
    layers = Layered.of("anatomy", doc, env, known=_KNOWN, source_file=source_file)
    shard_t = layers.shard(shard, "IMOCAP_ANATOMY_SHARD")
    rate = layers.number("rate_hz", rate_hz, 60.0)
    if not 15.0 <= rate <= 240.0:
        raise ConfigError(f"{layers.where}: anatomy.rate_hz must be 15–240 Hz (got {rate:g}); 60 is the default")
    return AnatomyConfig(
        shard=shard_t,
        subjects=layers.subjects(subjects, "IMOCAP_ANATOMY_SUBJECTS"),
        rate_hz=rate,
        state_dir=layers.state_dir(state_dir, "IMOCAP_ANATOMY_STATE_DIR", "anatomy"),
        auto_calibrate=layers.boolean("auto_calibrate", auto_calibrate, "IMOCAP_ANATOMY_AUTO_CALIBRATE", True),
        still_s=layers.number("still_s", still_s, 1.5),
        stale_after_s=layers.number("stale_after_s", None, 0.1),
        max_wait_ms=layers.number("max_wait_ms", None, 50.0),
        source_file=source_file,
    )
