"""Bundles written from columns: one array per field for all of a bundle's batches (the live path's fast form).

Ingest and fusion hold a tick's samples as arrays with the batches' rows one after another (sensor-major):
``columns[f]`` is [N, ...] for N = sum(counts) samples, batch i's rows after batch i − 1's. Encoding a bundle
from them puts each field's bytes into a template of the bundle at once (imocap.bus.wire), instead of one
protobuf object per batch; the bytes equal :func:`imocap.bus.codec.encode_imu_bundle` /
:func:`~imocap.bus.codec.encode_orientation_bundle` of the same batches (tests/bus/test_columns.py).

    head = imu_head("demo/s01", "left_wrist", node_id=3, hub_id=1, part="icm20602_mmc3416")
    payload = encode_bundle("ImuBatch", "demo/s01", [head], [10], {"t_ns": t, "acc": acc, ...})
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from imocap.bus import wire
from imocap.bus.codec import LAYOUT, PACKED, CodecError
from imocap.bus.proto_gen import imu_pb2, orientation_pb2

_MESSAGES = {"ImuBatch": imu_pb2.ImuBatch, "OrientationBatch": orientation_pb2.OrientationBatch}

#: Each batch message's packed arrays in field-number order: (name, field number, little-endian dtype, its size).
_ARRAYS: dict[str, tuple[tuple[str, int, str, int], ...]] = {
    name: tuple(
        sorted(
            (
                (f, _MESSAGES[name].DESCRIPTOR.fields_by_name[f + "_le"].number, dt, np.dtype(dt).itemsize)
                for f, dt in PACKED[name].items()
            ),
            key=lambda x: x[1],
        )
    )
    for name in _MESSAGES
}


def imu_head(
    subject: str, sensor: str, *, node_id: int = 0, hub_id: int = 0, part: str = "", calibrated: bool = False
) -> bytes:
    """ImuBatch's scalar fields (1–7) for one sensor, layout 2."""
    return wire.head([(1, subject), (2, sensor), (3, node_id), (4, hub_id), (5, part), (6, calibrated), (7, LAYOUT)])


def orientation_head(subject: str, sensor: str, *, filter: str = "") -> bytes:
    """OrientationBatch's scalar fields (1–4) for one sensor, layout 2."""
    return wire.head([(1, subject), (2, sensor), (3, filter), (4, LAYOUT)])


def encode_bundle(
    message: str,
    subject: str,
    heads: Sequence[bytes],
    counts: Sequence[int],
    columns: Mapping[str, np.ndarray | None],
) -> bytes:
    """One bundle (ImuBundle for ``message`` "ImuBatch", OrientationBundle for "OrientationBatch") of
    ``subject``: batch i is ``heads[i]`` with ``counts[i]`` samples of each array in ``columns`` (field name as
    in :data:`imocap.bus.codec.PACKED` → [N, ...] in the field's units, N = sum(counts); None or missing:
    the field is left out, as an absent array is)."""
    n_total = int(sum(counts))
    arrays = []
    for f, number, dt, itemsize in _ARRAYS[message]:
        a = columns.get(f)
        if a is None:
            continue
        if a.shape[0] != n_total:
            raise CodecError(f"{message}.{f}: {a.shape[0]} rows for batches of {n_total} samples in all")
        size = itemsize * (a.size // n_total if n_total else 0)
        arrays.append((number, wire.le_bytes(a, dt), size))
    return wire.bundle(wire.scalar_field(1, subject), heads, counts, arrays)
