"""Protobuf wire format written directly, for the live path's bundles (ImuBundle, OrientationBundle).

A bundle is a subject and B batches; each batch is a few scalar fields that stay the same for a sensor (its
*head*: subject, sensor, ids, layout) and packed array fields (layout 2: ``bytes`` of little-endian values).
Building B protobuf objects and serializing them costs twice or more the CPU of writing the same bytes from
one array per field, placed into a template of the bundle made once per shape (:func:`bundle`;
bench/bundle_codec_cost.py). The bytes are exactly what ``SerializeToString`` writes (fields in number order,
proto3 defaults left out), which the tests hold equal on random messages; any protobuf reader decodes them.

Wire format (protobuf encoding guide): a field is its key ``number << 3 | wire_type`` as a varint, then a
varint (type 0) or a varint length and that many bytes (type 2).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

VARINT, LEN = 0, 2


def varint(n: int) -> bytes:
    """``n`` ≥ 0 as a base-128 varint (low groups first, high bit set on all but the last byte)."""
    if n < 0:
        raise ValueError(f"varint: {n} is negative (the live path writes only unsigned fields)")
    out = bytearray()
    while n > 0x7F:
        out.append((n & 0x7F) | 0x80)
        n >>= 7
    out.append(n)
    return bytes(out)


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


def bundle(
    prefix: bytes, heads: Sequence[bytes], counts: Sequence[int], arrays: Sequence[tuple[int, np.ndarray, int]]
) -> bytes:
    """A bundle: ``prefix`` (its own fields before the batches), then each batch as field 2 (key, length,
    message). Batch i is ``heads[i]`` then, for each ``(number, data, size)`` of ``arrays`` (in number order,
    after the head's fields), its slice of ``data`` ([sum(counts) · size] uint8, the batches' bytes one after
    another): ``counts[i]`` samples of ``size`` bytes. A slice of no bytes is left out, as protobuf does.

    Where every byte goes depends only on the prefix, heads, counts and sizes, which a live stream repeats
    every tick: that layout is made once (:func:`_layout`), and a bundle is then a copy of its template with
    every array's bytes put in place by one indexed assignment.
    """
    counts = tuple(int(n) for n in counts)
    if len(counts) != len(heads):
        raise ValueError(f"wire.bundle: {len(heads)} heads for {len(counts)} counts")
    shape = (prefix, tuple(heads), counts, tuple((number, size) for number, _, size in arrays))
    layout = _LAYOUTS.get(shape)
    if layout is None:
        layout = _layout(*shape)
        if len(_LAYOUTS) >= 64:  # ticks of many shapes (a ragged stream): keep the newest
            del _LAYOUTS[next(iter(_LAYOUTS))]
        _LAYOUTS[shape] = layout
    template, where = layout
    out = template.copy()
    out[where] = np.concatenate([data for _, data, _ in arrays]) if arrays else b""
    return out.tobytes()


#: a bundle's shape (prefix, heads, counts, (number, size) per array) → its template and where the arrays'
#: bytes go (all arrays' positions, array after array, each batch after batch)
_LAYOUTS: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def _layout(prefix: bytes, heads: tuple[bytes, ...], counts: tuple[int, ...], arrays: tuple[tuple[int, int], ...]):
    """The bytes of a bundle of this shape with zeros for the arrays' data, and the positions of the arrays' data
    (array after array, each batch after batch, as the data is laid out)."""
    out, places = bytearray(prefix), [[] for _ in arrays]
    outer = key(2, LEN)
    for h, n in zip(heads, counts, strict=True):
        body = bytearray(h)
        spans = []
        for j, (number, size) in enumerate(arrays):
            if n * size:
                body += key(number, LEN) + varint(n * size)
                spans.append((j, len(body), n * size))
                body += bytes(n * size)
        out += outer + varint(len(body))
        base = len(out)
        out += body
        for j, a, nbytes in spans:
            places[j].append(np.arange(base + a, base + a + nbytes))
    where = np.concatenate([np.zeros(0, np.int64)] + [a for p in places for a in p])
    return np.frombuffer(bytes(out), np.uint8).copy(), where


def le_bytes(a: np.ndarray, dtype: str) -> np.ndarray:
    """``a`` as packed little-endian ``dtype`` values, C order, viewed as bytes: [a.nbytes] uint8 (no copy when
    it is already so)."""
    return np.ascontiguousarray(a, dtype=dtype).reshape(-1).view(np.uint8)
