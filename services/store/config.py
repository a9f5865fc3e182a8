"""Store service configuration: the ``store`` section of the json5 file, then environment, then flags.

    store: {
      dir: "~/.local/share/imocap/recordings",  // recordings: <dir>/<site>/<person>/<session>-<part>.mcap
      keys: ["mocap/**"],          // key expressions archived (lossless subscription)
      flush_s: 0.5,                // chunk handed to the OS at least this often: the loss bound of a kill -9
      fsync: true,                 // also fsync at each flush (survives power loss, costs one fsync per open file)
      max_file_mb: 256,            // rotate a session's file past this size, MB
      max_file_s: 600,             // ... or past this duration (receive time), s
      session_gap_s: 60,           // a subject silent this long ends its session (file closed)
      chunk_kb: 4096,              // chunk closed early past this many uncompressed kB
      max_pending_mb: 256,         // held in memory while the disk refuses (beyond: oldest dropped)
      retry_s: 2,                  // retry a refused disk this often, s
      history_max_replies: 10000,  // most messages one history query answers (the rest: ask again from next_from)
      skeleton_hz: 20,             // foxglove.FrameTransforms of the poses on foxglove/<site>/<person>/skeleton
      retention_days: 0,           // remove recordings last written longer ago than this (checked each minute; 0: keep)
    }

Environment: IMOCAP_STORE_DIR, IMOCAP_STORE_KEYS (comma-separated), IMOCAP_STORE_FSYNC (true/false),
IMOCAP_STORE_RETENTION_DAYS.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from imocap.bus.config import ConfigError
from imocap.bus.layered import Layered

_KNOWN = {
    "dir",
    "keys",
    "flush_s",
    "fsync",
    "max_file_mb",
    "max_file_s",
    "session_gap_s",
    "chunk_kb",
    "max_pending_mb",
    "retry_s",
    "history_max_replies",
    "skeleton_hz",
    "retention_days",
}


def default_dir(env: Mapping[str, str] | None = None) -> Path:
    """``$XDG_DATA_HOME/imocap/recordings``, or ``~/.local/share/imocap/recordings``."""
    env = os.environ if env is None else env
    base = env.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "imocap" / "recordings"


@dataclass(frozen=True)
class StoreConfig:
    dir: Path
    keys: tuple[str, ...] = ("mocap/**",)
    flush_s: float = 0.5
    fsync: bool = True
    max_file_bytes: int = 256 * 2**20
    max_file_s: float = 600.0
    session_gap_s: float = 60.0
    chunk_bytes: int = 4 * 2**20
    max_pending_bytes: int = 256 * 2**20
    retry_s: float = 2.0
    history_max_replies: int = 10_000
    skeleton_hz: float = 20.0
    retention_s: float = 0.0  # 0: keep every recording
    source_file: str | None = None

    def history_keys(self) -> list[str]:
        """The queryable of every subject's history (``**`` also matches none: ``.../history`` itself)."""
        return ["mocap/*/*/history/**"]


def load_store_config(
    doc: Mapping[str, Any] | None = None,
    env: Mapping[str, str] | None = None,
    *,
    dir: str | None = None,
    keys: str | None = None,
    flush_s: float | None = None,
    fsync: bool | None = None,
    max_file_mb: float | None = None,
    max_file_s: float | None = None,
    session_gap_s: float | None = None,
    skeleton_hz: float | None = None,
    retention_days: float | None = None,
    source_file: str | None = None,
) -> StoreConfig:
    """Merge the file's ``store`` section, the environment and flags; raise ConfigError saying what to fix."""
    import zenoh

    layers = Layered.of("store", doc, env, known=_KNOWN, source_file=source_file)
    d = layers.pick("dir", dir, "IMOCAP_STORE_DIR")
    folder = Path(str(d)).expanduser() if d else default_dir(layers.env)
    ks = layers.pick("keys", keys, "IMOCAP_STORE_KEYS", ["mocap/**"])
    if isinstance(ks, str):
        ks = [k.strip() for k in ks.split(",") if k.strip()]
    for k in ks:
        try:
            zenoh.KeyExpr(str(k))
        except Exception as e:  # noqa: BLE001 - zenoh's error says what is wrong with it
            raise ConfigError(f"{layers.where}: store.keys: {k!r} is not a key expression ({e})") from None
    flush = layers.number("flush_s", flush_s, 0.5)
    if flush > 10:
        raise ConfigError(
            f"{layers.where}: store.flush_s must be ≤ 10 s (got {flush:g}); it bounds the loss on a crash"
        )
    return StoreConfig(
        dir=folder,
        keys=tuple(dict.fromkeys(str(k) for k in ks)),
        flush_s=flush,
        fsync=layers.boolean("fsync", fsync, "IMOCAP_STORE_FSYNC", True),
        max_file_bytes=int(layers.number("max_file_mb", max_file_mb, 256.0) * 2**20),
        max_file_s=layers.number("max_file_s", max_file_s, 600.0),
        session_gap_s=layers.number("session_gap_s", session_gap_s, 60.0),
        chunk_bytes=layers.integer("chunk_kb", None, 4096) * 1024,
        max_pending_bytes=int(layers.number("max_pending_mb", None, 256.0) * 2**20),
        retry_s=layers.number("retry_s", None, 2.0),
        history_max_replies=layers.integer("history_max_replies", None, 10_000, high=1_000_000),
        skeleton_hz=layers.number("skeleton_hz", skeleton_hz, 20.0, allow_zero=True),
        retention_s=86400.0
        * layers.positive(
            "retention_days",
            layers.pick("retention_days", retention_days, "IMOCAP_STORE_RETENTION_DAYS", 0) or 0,
            allow_zero=True,
        ),
        source_file=source_file,
    )
