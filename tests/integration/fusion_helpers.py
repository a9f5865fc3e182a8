"""Helpers of the fusion service integration tests: a subscriber that records who sent what, the walk, the pipeline."""

from __future__ import annotations

import threading
import time
from collections import defaultdict

import numpy as np

from imocap.bus import codec
from imocap.bus.lossless import declare_lossless_subscriber
from imocap.core.recording import Recording

SUBJECT = "demo/s01"
RATE = 1000.0


class BySource:
    """Lossless subscriber keeping, per key, the decoded messages and the zenoh session id that sent each."""

    def __init__(self, session, keyexpr: str) -> None:
        self.messages: dict[str, list] = defaultdict(list)
        self.sources: dict[str, set[str]] = defaultdict(set)
        self.sent_by: dict[str, list[str]] = defaultdict(list)  # per message, in arrival order
        self._lock = threading.Lock()
        self.sub, self.listener = declare_lossless_subscriber(session, keyexpr, self._on)

    def _on(self, sample) -> None:
        key = str(sample.key_expr)
        m = codec.decode(key, sample.payload.to_bytes())
        src = sample.source_info
        zid = str(src.source_id.zid) if src is not None and src.source_id is not None else "?"
        with self._lock:
            self.messages[key].append(m)
            self.sources[key].add(zid)
            self.sent_by[key].append(zid)

    def n_samples(self) -> int:
        with self._lock:
            return sum(len(m) for ms in self.messages.values() for m in ms)

    def wait(self, predicate, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate(self):
                return True
            time.sleep(0.05)
        return predicate(self)


def walk_recording(path, seconds: float, seed: int) -> Recording:
    """A synthetic walk in a homogeneous field as calibrated sensors deliver it after ingest (noise, quantisation,
    bias drift, timing; no calibration or iron errors, those are the calibration stage's). Acc/gyr at RATE, the field
    at the part's own rate (ICM-20602 + MMC3416: 500 Hz, every other sample), as the hub simulator plays it."""
    from imocap.core.sim import synthesize_recording
    from imocap.core.sim.errors import ErrorConfig

    rec = synthesize_recording(
        "walk", seconds, RATE, seed=seed, errors=ErrorConfig(calibration=False, sensor_iron=False)
    )
    rec.save(path)
    return rec


def start_pipeline(processes, router, tmp_path, rec_path, seconds):
    pty = tmp_path / "hub"
    hub = processes.start(
        "hub-sim",
        "hub-sim",
        "--recording",
        str(rec_path),
        "--pty",
        str(pty),
        "--rate",
        f"{RATE:g}",
        "--seconds",
        f"{seconds:g}",
        "--wait-start",
    )
    hub.wait_for("waiting for START")
    ing = processes.start("ingest", "ingest", "--port", str(pty), "--router", router.endpoint, "--subject", SUBJECT)
    ing.wait_for("ingest: publishing")
    return hub, ing


def stream(msgs, fields: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The messages' arrays joined along time."""
    return {f: np.concatenate([getattr(m, f) for m in msgs]) for f in fields}


RAW = ("t_ns", "acc", "gyr", "mag")
ORI = ("t_ns", "q_world_from_sensor", "cov", "flags")


def start_fusion(processes, router, state_dir, name: str = "fusion", *extra: str):
    """A ``imocap fusion serve`` process on ``router`` with checkpoints in ``state_dir``, subscribed."""
    p = processes.start(name, "fusion", "serve", "--router", router.endpoint, "--state-dir", str(state_dir), *extra)
    p.wait_for("fusion: shard")
    return p
