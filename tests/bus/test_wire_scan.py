"""The compiled bundle scan (imocap.bus.wire_scan) decodes exactly what the protobuf runtime does, or leaves it."""

from __future__ import annotations

import numpy as np
import pytest

from imocap.bus import codec, wire
from imocap.bus.codec import ImuColumns, ImuSamples


def _batch(rng, i: int, n: int, temp: bool = True) -> ImuSamples:
    return ImuSamples(
        subject="lab/p1",
        sensor=["left_wrist", "pelvis", "s" * 150, "right_foot", "ünï"][i],  # a long name; a non-ASCII one
        t_ns=rng.integers(0, 2**62, n),
        acc=rng.normal(size=(n, 3)),
        gyr=rng.normal(size=(n, 3)),
        mag=rng.normal(size=(n, 3)),
        temp=rng.normal(size=n) if temp or i % 3 else None,
        status=rng.integers(0, 8, n).astype(np.uint32),
        rx_ns=rng.integers(0, 2**62, n),
        seq=rng.integers(0, 2**40, n).astype(np.uint64),
        node_id=i,
        part="icm20602_mmc3416",
    )


def _payloads(rng) -> list[bytes]:
    """Bundles as ingest writes them, and odd ones: ragged, empty batches, non-ASCII names, a batch in layout 0,
    unknown fields, fields out of order or twice."""
    out = []
    for case in range(12):
        B = int(rng.integers(2, 5))
        counts = [10] * B if case % 2 else rng.integers(0, 12, B).tolist()
        names = case % 4 != 3  # every fourth case has the non-ASCII sensor
        batches = [_batch(rng, i if names or i != 1 else 4, n, temp=case != 8) for i, n in enumerate(counts)]
        b = codec.ImuBundle(subject="lab/p1", batches=[codec._imu_message(x) for x in batches])
        if case == 4:
            b.batches[1].layout = 0
        payload = b.SerializeToString()
        if case == 6:  # an unknown field in the bundle and in a batch, a batch's times written twice
            extra = wire.scalar_field(9, b"x" * 5)
            inner = b.batches[0].SerializeToString() + extra + wire.scalar_field(20, b.batches[0].t_ns_le)
            payload = (
                wire.scalar_field(1, "lab/p1")
                + extra
                + b"".join(wire.scalar_field(2, m) for m in [inner, *(x.SerializeToString() for x in b.batches[1:])])
            )
        out.append(payload)
    return out


def _decoded(payload: bytes, scanned: bool, monkeypatch):
    with monkeypatch.context() as m:
        if not scanned:
            m.setattr(codec, "_imu_scanned", lambda payload, fields: None)
        try:
            got = codec.decode_imu_columns(payload, extras=True)
        except Exception as e:  # noqa: BLE001 - both ways must refuse the same payloads
            return ("error", type(e).__name__)
    if isinstance(got, ImuColumns):
        return ("columns", got.counts, got.sensors, got.meta, {k: v.tolist() for k, v in got.columns.items()})
    return ("batches", [repr(b) for b in got])


def _same(a, b) -> bool:
    return repr(a) == repr(b)  # NaN-safe (repr of lists and arrays)


def test_live_bundles_are_scanned_and_equal_the_protobuf_runtime(monkeypatch):
    rng = np.random.default_rng(1)
    scanned = 0
    for payload in _payloads(rng):
        fast, slow = _decoded(payload, True, monkeypatch), _decoded(payload, False, monkeypatch)
        assert _same(fast, slow)
        scanned += codec._imu_scanned(payload, codec._JOINED_ALL) is not None
    assert scanned >= 4  # the ingest-like bundles are scanned; the odd ones may be left to protobuf


@pytest.mark.parametrize("seed", range(3))
def test_damaged_bundles_decode_as_the_protobuf_runtime_decodes_them(seed, monkeypatch):
    rng = np.random.default_rng(seed)
    payloads = _payloads(rng)
    for _ in range(150):
        p = bytearray(payloads[int(rng.integers(len(payloads)))])
        kind = rng.integers(3)
        if kind == 0:
            p = p[: int(rng.integers(len(p)))]  # cut short
        elif kind == 1:
            for i in rng.integers(0, len(p), int(rng.integers(1, 4))):
                p[i] = int(rng.integers(256))  # bytes changed
        else:
            p[int(rng.integers(len(p))) : int(rng.integers(len(p)))] = b""  # a piece left out
        assert _same(_decoded(bytes(p), True, monkeypatch), _decoded(bytes(p), False, monkeypatch))
