"""Protobuf wire format written directly, for the live path's bundles (ImuBundle, OrientationBundle).

A bundle is a subject and B batches; each batch is a few scalar fields that stay the same for a sensor (its
*head*: subject, sensor, ids, layout) and packed array fields (layout 2: ``bytes`` of little-endian values).
Building B protobuf objects and serializing them costs ~15 µs a batch in Python; writing the same bytes from
one packed blob per array field, cut per batch, costs a few µs. The bytes are exactly what
``SerializeToString`` writes (fields in number order, proto3 defaults left out), which the tests hold equal on
random messages; any protobuf reader decodes them.

Wire format (protobuf encoding guide): a field is its key ``number << 3 | wire_type`` as a varint, then a
varint (type 0) or a varint length and that many bytes (type 2).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

VARINT, LEN = 0, 2


def varint(n: int) -> bytes:
    """``n`` ≥ 0 as a base-128 varint (low groups first, high bit set on all but the last byte)."""
    if 0 <= n < len(_SMALL):
        return _SMALL[n]
    return _varint(n)


def _varint(n: int) -> bytes:
    if n < 0:
        raise ValueError(f"varint: {n} is negative (the live path writes only unsigned fields)")
    out = bytearray()
    while n > 0x7F:
        out.append((n & 0x7F) | 0x80)
        n >>= 7
    out.append(n)
    return bytes(out)


_SMALL = [bytes([n]) for n in range(128)] + [bytes([n & 0x7F | 0x80, n >> 7]) for n in range(128, 1 << 14)]


def key(number: int, wire_type: int) -> bytes:
    return varint(number << 3 | wire_type)


def scalar_field(number: int, value: int | bool | str | bytes) -> bytes:
    """One field as protobuf writes it: nothing for a proto3 default (0, False, empty), else key and value."""
    if not value:
        return b""
    if not isinstance(value, str | bytes):
        return key(number, VARINT) + varint(int(value))
    data = value.encode() if isinstance(value, str) else value
    return key(number, LEN) + varint(len(data)) + data


def head(fields: Sequence[tuple[int, int | bool | str | bytes]]) -> bytes:
    """The scalar fields of a message, ``(number, value)`` in number order."""
    return b"".join(scalar_field(n, v) for n, v in fields)


def packed_batches(
    heads: Sequence[bytes], counts: Sequence[int], arrays: Sequence[tuple[int, bytes, int]], *, bundle_field: int = 2
) -> bytes:
    """A bundle's batches as its repeated ``bundle_field`` (each: key, length, message), joined.

    Batch i is ``heads[i]`` then, for each ``(number, blob, size)`` of ``arrays`` (in number order, after the
    head's fields), that field's slice of ``blob`` for batch i: ``counts[i]`` samples of ``size`` bytes, the
    batches one after another in ``blob``. A slice of no bytes is left out, as protobuf does.

    The array fields of all batches are laid out at once as one [B, L] byte matrix when every batch has the
    same count (a live tick), else batch by batch; the heads, which differ in length, are joined around it.
    """
    if not heads:
        return b""
    counts = [int(n) for n in counts]
    if len(counts) != len(heads):
        raise ValueError(f"packed_batches: {len(heads)} heads for {len(counts)} counts")
    if min(counts) == max(counts):
        bodies = _equal_bodies(len(heads), counts[0], arrays)
    else:
        bodies = _ragged_bodies(counts, arrays)
    outer = key(bundle_field, LEN)
    parts = []
    for h, body in zip(heads, bodies, strict=True):
        parts += (outer, varint(len(h) + len(body)), h, body)
    return b"".join(parts)


def _field_prefix(number: int, nbytes: int) -> bytes:
    return key(number, LEN) + varint(nbytes) if nbytes else b""


_LAYOUTS: dict[tuple, tuple[np.ndarray, list[tuple[int, int]]]] = {}  # a tick's shape → template, data columns


def _equal_layout(n_batches: int, n: int, arrays: Sequence[tuple[int, bytes, int]]):
    """The [B, L] byte template of equal batches (every field's key and length filled in) and, per array, the
    columns its data takes; made once per shape of tick."""
    shape = (n_batches, n, tuple((number, size) for number, _, size in arrays))
    got = _LAYOUTS.get(shape)
    if got is None:
        row, spans = bytearray(), []
        for number, _, size in arrays:
            row += _field_prefix(number, n * size)
            spans.append((len(row), len(row) + n * size))
            row += bytes(n * size)
        template = np.tile(np.frombuffer(bytes(row), np.uint8), (n_batches, 1))
        got = _LAYOUTS[shape] = (template, spans)
        if len(_LAYOUTS) > 64:  # ticks of many shapes (a ragged stream): keep the newest
            del _LAYOUTS[next(iter(_LAYOUTS))]
    return got


def _equal_bodies(n_batches: int, n: int, arrays: Sequence[tuple[int, bytes, int]]) -> list[bytes]:
    """The array fields of ``n_batches`` batches of ``n`` samples each, one bytes per batch."""
    template, spans = _equal_layout(n_batches, n, arrays)
    rows = template.copy()
    for (_, blob, _), (a, b) in zip(arrays, spans, strict=True):
        if b > a:
            rows[:, a:b] = np.frombuffer(blob, np.uint8).reshape(n_batches, b - a)
    data = rows.tobytes()
    L = rows.shape[1]
    return [data[i * L : (i + 1) * L] for i in range(n_batches)]


def _ragged_bodies(counts: list[int], arrays: Sequence[tuple[int, bytes, int]]) -> list[bytes]:
    """The array fields of batches of different ``counts``, one bytes per batch."""
    out, start = [], 0
    for n in counts:
        parts = []
        for number, blob, size in arrays:
            pre = _field_prefix(number, n * size)
            if pre:
                parts += (pre, blob[start * size : (start + n) * size])
        out.append(b"".join(parts))
        start += n
    return out


def le_blob(a: np.ndarray, dtype: str) -> bytes:
    """``a`` as packed little-endian ``dtype`` values, C order (one blob for all batches of a field)."""
    return np.ascontiguousarray(a, dtype=dtype).tobytes()
