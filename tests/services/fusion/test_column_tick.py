"""The fusion tick in arrays (services/fusion/column_tick.py) publishes exactly what the general tick does."""

from __future__ import annotations

import types

import numpy as np
import pytest

import services.fusion.service as fusion_service
from imocap.bus import codec, keys
from imocap.bus.codec import ImuSamples
from imocap.bus.service import Counters
from imocap.core.sim import synthesize_recording
from services.fusion.config import load_fusion_config
from services.fusion.resume import Resume

RATE = 500.0
SUBJECTS = ("lab/p1", "lab/p2")


class _Service:
    """What Fusion._on_raw and _process use of a bus service."""

    def __init__(self) -> None:
        self.counters = Counters()
        self.stopping = False
        self.session = None
        self.errors: list[str] = []

    def error(self, message: str) -> None:
        self.errors.append(message)

    def publish_event(self, *args, **kwargs) -> None:
        pass


class _Recorder:
    def __init__(self, key: str, out: list) -> None:
        self.key, self.out = key, out

    def put(self, payload: bytes) -> None:
        self.out.append((self.key, payload))


@pytest.fixture(scope="module")
def rec():
    return synthesize_recording("walk", 3.0, RATE, seed=5)


def _ticks(rec, rng) -> list[list[tuple[str, bytes]]]:
    """Raw bundles of two subjects (3 sensors each), mostly 10 samples a sensor and tick; some ticks ragged,
    some with a sensor missing or sending twice (in two bundles, or two batches in one), like a live stream's odd
    moments."""
    T, dt = rec.n_samples, int(1e9 / RATE)
    pos = {(s, i): 0 for s in SUBJECTS for i in range(3)}
    ticks = []
    for tick in range(T // 10 - 2):
        odd = tick % 7 == 3
        twice = tick % 13 == 8  # a sensor's two batches in one bundle (ingest cut two batches at once)
        row = []
        for subject in SUBJECTS:
            batches = []
            for i in [0, 1, 2, 2] if twice else range(3):
                n = int(rng.integers(5, 15)) if odd else 10
                if odd and i == 1 and subject == SUBJECTS[1]:
                    n = 0  # this sensor sends nothing this tick
                a = pos[(subject, i)]
                sl = slice(a, min(a + n, T))
                pos[(subject, i)] = sl.stop
                t = 10**9 + np.arange(sl.start, sl.stop, dtype=np.int64) * dt + 1000 * i
                batches.append(ImuSamples(subject=subject, sensor=rec.sensors[i], t_ns=t, rx_ns=t + 5,
                                          acc=rec.acc[sl, i], gyr=rec.gyr[sl, i], mag=rec.mag[sl, i]))  # fmt: skip
            row.append((keys.imu_raw_bundle(subject), codec.encode_imu_bundle(subject, batches)))
        ticks.append(row)
    return ticks


def _run(ticks, in_arrays: bool, monkeypatch) -> tuple[list, Counters]:
    cfg = load_fusion_config()
    f = fusion_service.Fusion(cfg, None)
    f.svc = _Service()
    f.resume = Resume.for_config(cfg, f.svc.counters, f.svc.error, checkpoints=False)
    out: list = []
    monkeypatch.setattr(fusion_service, "declare_lossless_publisher", lambda s, key, **kw: _Recorder(key, out))
    if not in_arrays:
        monkeypatch.setattr(fusion_service.Fusion, "_in_arrays", lambda self, batch: False)
    for i, row in enumerate(ticks):
        for key, payload in row:
            f._on_raw(types.SimpleNamespace(key_expr=key, payload=types.SimpleNamespace(to_bytes=lambda p=payload: p)))
        if i % 11 != 5:  # now and then two ticks' messages are taken together
            f._process(f._take_pending())
    f._process(f._take_pending())
    assert not f.svc.errors
    return out, f.svc.counters


def test_the_tick_in_arrays_publishes_the_bytes_of_the_general_tick(rec, monkeypatch):
    ticks = _ticks(rec, np.random.default_rng(0))
    general, c_general = _run(ticks, False, monkeypatch)
    monkeypatch.undo()
    fast, c_fast = _run(ticks, True, monkeypatch)
    assert c_general.get("ticks_in_arrays") == 0
    assert c_fast.get("ticks_in_arrays") > len(ticks) // 2  # most ticks; the odd ones go the general way
    assert len(fast) == len(general)
    assert fast == general
    for name in ("samples_in", "samples_published", "filter_calls", "messages_in"):
        assert c_fast.get(name) == c_general.get(name), name
