"""Bundles written from columns (imocap.bus.columns, imocap.bus.wire) equal protobuf's own serialization."""

from __future__ import annotations

import numpy as np
import pytest

from imocap.bus import codec, wire
from imocap.bus.codec import CodecError, ImuSamples, Orientations
from imocap.bus.columns import encode_bundle, imu_head, orientation_head


def _imu(rng, subject: str, i: int, n: int, full: bool) -> ImuSamples:
    opt = (lambda a: a) if full else (lambda a: None)
    return ImuSamples(
        subject=subject,
        sensor=f"s{i}" + "x" * (200 * (i == 2)),  # a name over 127 bytes: a two-byte length
        t_ns=rng.integers(-(2**62), 2**62, n),
        acc=rng.normal(size=(n, 3)),
        gyr=rng.normal(size=(n, 3)),
        mag=np.where(rng.random((n, 3)) < 0.3, np.nan, rng.normal(size=(n, 3))),
        temp=opt(rng.normal(size=n)),
        status=opt(rng.integers(0, 2**32, n, dtype=np.uint32)),
        rx_ns=opt(rng.integers(0, 2**62, n)),
        seq=opt(rng.integers(0, 2**64, n, dtype=np.uint64)),
        node_id=int(rng.integers(0, 3)) * 100,  # 0 is left out, 200 takes two bytes
        hub_id=int(rng.integers(0, 2)),
        part="" if i % 2 else "icm20602_mmc3416",
        calibrated=bool(i % 2),
    )


def _columns(batches, names) -> dict[str, np.ndarray | None]:
    out = {}
    for f in names:
        vals = [getattr(b, f) for b in batches]
        out[f] = None if vals[0] is None else np.concatenate(vals)
    return out


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("full", [True, False])
def test_imu_bundle_from_columns_equals_protobuf(seed, full):
    rng = np.random.default_rng(seed)
    counts = rng.integers(0, 25, 5) if seed % 2 else np.full(5, 10)
    batches = [_imu(rng, "site/p1", i, int(n), full) for i, n in enumerate(counts)]
    heads = [
        imu_head(b.subject, b.sensor, node_id=b.node_id, hub_id=b.hub_id, part=b.part, calibrated=b.calibrated)
        for b in batches
    ]
    got = encode_bundle("ImuBatch", "site/p1", heads, counts, _columns(batches, codec.PACKED["ImuBatch"]))
    assert got == codec.encode_imu_bundle("site/p1", batches)
    back = codec.decode_imu_bundle(got)
    assert [len(b) for b in back] == list(counts)


@pytest.mark.parametrize("seed", range(4))
def test_orientation_bundle_from_columns_equals_protobuf(seed):
    rng = np.random.default_rng(seed)
    counts = rng.integers(0, 25, 4)
    batches = [
        Orientations(
            subject="a/b",
            sensor=f"s{i}",
            t_ns=rng.integers(0, 2**62, n),
            q_world_from_sensor=rng.normal(size=(n, 4)),
            cov=rng.normal(size=(n, 3, 3)),
            gyr_bias=rng.normal(size=(n, 3)),
            flags=rng.integers(0, 4096, n).astype(np.uint32),
            rx_ns=None if seed == 0 else rng.integers(0, 2**62, n),
            filter="ekf2/1",
        )
        for i, n in enumerate(int(c) for c in counts)
    ]
    heads = [orientation_head(o.subject, o.sensor, filter=o.filter) for o in batches]
    cols = _columns(batches, codec.PACKED["OrientationBatch"])
    got = encode_bundle("OrientationBatch", "a/b", heads, counts, cols)
    assert got == codec.encode_orientation_bundle("a/b", batches)


def test_rows_that_do_not_match_the_counts_are_refused():
    with pytest.raises(CodecError, match="3 rows for batches of 4"):
        encode_bundle("ImuBatch", "a/b", [b"", b""], [2, 2], {"t_ns": np.zeros(3, np.int64)})


def test_varint_matches_the_encoding_guide():
    assert wire.varint(1) == b"\x01"
    assert wire.varint(150) == b"\x96\x01"  # the guide's example
    assert wire.varint(2**64 - 1) == b"\xff" * 9 + b"\x01"
    with pytest.raises(ValueError):
        wire.varint(-1)
