"""Helpers of the fusion service integration tests: the walk, the pipeline, streams per sensor."""

from __future__ import annotations

import numpy as np

from imocap.core.recording import Recording

SUBJECT = "demo/s01"
RATE = 1000.0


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
    hub = processes.hub_sim(rec_path, ("--pty", str(pty)), RATE, seconds=seconds)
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
