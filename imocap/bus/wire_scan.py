"""Protobuf wire format read by one compiled scan, for the live path's bundles (ImuBundle, OrientationBundle).

A bundle is its subject (field 1) and B batch messages (field 2); a batch is scalar fields and packed array
fields (``bytes``). Reading it with the protobuf runtime costs a copy and a Python object per field access:
~50–100 µs for the 12 ten-sample batches of a live tick, most of the fusion service's receive work.
:func:`packed_columns` walks the bytes once (numba: per batch and field number, where the field's bytes are,
or its varint value), checks that every batch has the array layout and whole arrays, and copies each field of
every batch into one array, in about half the CPU (bench/bundle_codec_cost.py). Anything else (layout 0, a short array,
damage) is left to the protobuf runtime (imocap.bus.codec falls back to it), and tests/bus/test_wire_scan.py
holds the two equal on random and damaged payloads.

Rules (protobuf encoding guide): a field is a varint key ``number << 3 | wire_type``, then a varint (type 0),
8 bytes (type 1), a varint length and that many bytes (type 2) or 4 bytes (type 5). A field seen twice keeps
the last, as protobuf does for singular fields.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

#: field numbers recorded per batch (0 is not a field number; higher ones are skipped as unknown)
MAX_FIELD = 32

OK, MALFORMED, UNSUPPORTED = 0, 1, 2


@numba.njit(cache=True, nogil=True)
def _varint(buf, i, end):
    """(value, next index) of the varint at ``buf[i]``; index −1 when it runs past ``end`` or 10 bytes."""
    value = np.uint64(0)
    shift = 0
    while i < end and shift < 70:
        b = buf[i]
        i += 1
        value |= np.uint64(b & 0x7F) << np.uint64(shift)
        if b < 0x80:
            return value, i
        shift += 7
    return value, -1


@numba.njit(cache=True, nogil=True)
def _fields(buf, start, end, off, length, value, seen, row, max_field):
    """Walk the fields of one message in ``buf[start:end]`` into row ``row`` of the tables; returns a status."""
    i = start
    while i < end:
        key, i = _varint(buf, i, end)
        if i < 0:
            return MALFORMED
        number, wire = np.int64(key >> np.uint64(3)), np.int64(key & np.uint64(7))
        if number == 0:
            return MALFORMED
        if wire == 0:
            v, i = _varint(buf, i, end)
            if i < 0:
                return MALFORMED
            if number < max_field:
                if seen[row, number] == 2:
                    return UNSUPPORTED  # the same field as bytes elsewhere: let protobuf decide
                value[row, number] = np.int64(v)
                seen[row, number] = 1
        elif wire == 2:
            n, i = _varint(buf, i, end)
            if i < 0 or n > np.uint64(end - i):
                return MALFORMED
            if number < max_field:
                if seen[row, number] == 1:
                    return UNSUPPORTED
                off[row, number] = i
                length[row, number] = np.int64(n)
                seen[row, number] = 2
            i += np.int64(n)
        elif wire == 1 or wire == 5:
            i += 8 if wire == 1 else 4
            if i > end:
                return MALFORMED
            if number < max_field:
                return UNSUPPORTED  # a fixed-width value where the live messages have none
        else:
            return UNSUPPORTED  # groups (3, 4) or an invalid type: the protobuf runtime decides
    return OK


@numba.njit(cache=True, nogil=True)
def _scan(buf, max_field):
    """The tables of a bundle in ``buf``: status, its subject's (offset, length), and per batch [B, max_field]
    each field's offset and length (type 2), value (type 0), and which it was (0 absent, 1 varint, 2 bytes)."""
    end = buf.shape[0]
    top_off = np.zeros((1, max_field), np.int64)
    top_len = np.zeros((1, max_field), np.int64)
    top_val = np.zeros((1, max_field), np.int64)
    top_seen = np.zeros((1, max_field), np.int8)
    n_batches, i = 0, 0
    while i < end:  # pass 1: the top level (the subject, and how many batches)
        key, i = _varint(buf, i, end)
        if i < 0:
            return MALFORMED, top_off[0], top_off, top_len, top_val, top_seen
        number, wire = np.int64(key >> np.uint64(3)), np.int64(key & np.uint64(7))
        if wire != 2 or number == 0:
            return UNSUPPORTED, top_off[0], top_off, top_len, top_val, top_seen
        n, i = _varint(buf, i, end)
        if i < 0 or n > np.uint64(end - i):
            return MALFORMED, top_off[0], top_off, top_len, top_val, top_seen
        if number == 1:
            top_off[0, 1], top_len[0, 1] = i, np.int64(n)
        elif number == 2:
            n_batches += 1
        i += np.int64(n)
    off = np.zeros((n_batches, max_field), np.int64)
    length = np.zeros((n_batches, max_field), np.int64)
    value = np.zeros((n_batches, max_field), np.int64)
    seen = np.zeros((n_batches, max_field), np.int8)
    subject = np.array([top_off[0, 1], top_len[0, 1]], np.int64)
    b, i = 0, 0
    while i < end:  # pass 2: each batch's fields
        key, i = _varint(buf, i, end)
        n, i = _varint(buf, i, end)
        if np.int64(key >> np.uint64(3)) == 2:
            status = _fields(buf, i, i + np.int64(n), off, length, value, seen, b, max_field)
            if status != OK:
                return status, subject, off, length, value, seen
            b += 1
        i += np.int64(n)
    return OK, subject, off, length, value, seen


@numba.njit(cache=True, nogil=True)
def _ascii(buf, start, n):
    for i in range(start, start + n):
        if buf[i] >= 0x80:
            return False
    return True


@numba.njit(cache=True, nogil=True)
def _packed(buf, numbers, sizes, name_number, layout_number, layout, repeated, strings, max_field):
    """The scan, its checks and the gathers of :func:`packed_columns` in one compiled call: status, per batch
    its samples [B] and the length of its name [B], one buffer with each field's data of every batch (field
    after field, in ``numbers`` order) then the names, and where each of those starts in it [F + 2]."""
    status, subject, off, length, value, seen = _scan(buf, max_field)
    B, F = off.shape[0], numbers.shape[0]
    counts = np.zeros(B, np.int64)
    name_len = np.zeros(B, np.int64)
    cuts = np.zeros(F + 2, np.int64)
    if status != OK or B == 0 or not _ascii(buf, subject[0], subject[1]):
        return max(status, UNSUPPORTED), counts, name_len, np.zeros(0, np.uint8), cuts
    total = 0
    for b in range(B):
        for r in strings:
            if not _ascii(buf, off[b, r], length[b, r]):
                return UNSUPPORTED, counts, name_len, np.zeros(0, np.uint8), cuts
        if seen[b, layout_number] != 1 or value[b, layout_number] != layout:
            return UNSUPPORTED, counts, name_len, np.zeros(0, np.uint8), cuts
        for r in repeated:
            if seen[b, r] != 0:
                return UNSUPPORTED, counts, name_len, np.zeros(0, np.uint8), cuts
        t = length[b, numbers[0]]
        if t % sizes[0]:
            return UNSUPPORTED, counts, name_len, np.zeros(0, np.uint8), cuts
        counts[b] = t // sizes[0]
        for j in range(numbers.shape[0]):
            if length[b, numbers[j]] != counts[b] * sizes[j]:
                return UNSUPPORTED, counts, name_len, np.zeros(0, np.uint8), cuts
            total += length[b, numbers[j]]
        name_len[b] = length[b, name_number]
        total += name_len[b]
    out = np.empty(total, np.uint8)
    k = 0
    for j in range(F + 1):
        number = numbers[j] if j < F else name_number
        cuts[j] = k
        for b in range(B):
            n = length[b, number]
            out[k : k + n] = buf[off[b, number] : off[b, number] + n]
            k += n
    cuts[F + 1] = k
    return OK, counts, name_len, out, cuts


@dataclass
class Packed:
    """A bundle's packed array fields, joined over its batches: ``counts`` [B] samples per batch, ``fields``
    (one uint8 array per field asked for, every batch's bytes one after another), the batches' ``names`` (the
    UTF-8 bytes of one string field, joined) and each name's length [B]."""

    counts: np.ndarray
    fields: list[np.ndarray]
    names: bytes
    name_len: np.ndarray


def packed_columns(
    payload: bytes,
    numbers: np.ndarray,
    sizes: np.ndarray,
    *,
    name: int,
    layout: tuple[int, int],
    repeated: np.ndarray,
    strings: np.ndarray,
) -> Packed | None:
    """The array fields ``numbers`` [F] (field numbers, the first the times) of every batch of a bundle, when
    each batch has the ``layout`` field (number, value) set, none of the ``repeated`` fields, its ``strings``
    fields and the bundle's subject in ASCII (the protobuf runtime checks UTF-8: what it would refuse must not
    pass here) and, for each array field, exactly its count × ``sizes`` [F] bytes (count from the first
    field); None otherwise or when the payload is malformed (the protobuf runtime decides then). ``name``: a
    string field returned too."""
    buf = np.frombuffer(payload, np.uint8)
    status, counts, name_len, out, cuts = _packed(buf, numbers, sizes, name, *layout, repeated, strings, MAX_FIELD)
    if status != OK:
        return None
    c = cuts.tolist()
    return Packed(counts, [out[a:b] for a, b in zip(c[:-2], c[1:-1], strict=False)], out[c[-2] :].tobytes(), name_len)
