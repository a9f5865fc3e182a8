"""The wired hub's byte protocol, version 1: constants, field layout and numpy dtypes.

proto/hub_protocol.md is the specification (with a worked example); this module is its code.
A hub frame carries one sample instant of up to 16 nodes; all integers are little-endian:

| offset | size | field | meaning |
|---|---|---|---|
| 0 | 2 | sync | ``A5 5A`` |
| 2 | 1 | version | 1 |
| 3 | 1 | hub_id | which hub (a host may read several) |
| 4 | 2 | seq | frame counter, +1 per frame, wraps at 65536 |
| 6 | 4 | time_us | hub sample clock in µs, wraps at 2³² (71.6 min) |
| 10 | 1 | n_nodes | N, 0–16 records follow |
| 11 | 1 | flags | 0 in version 1 (other values are rejected) |
| 12 | 22·N | records | node records, below |
| 12+22·N | 2 | crc | CRC-16/CCITT-FALSE of bytes 2 … 11+22·N |

A node record (22 bytes): node_id u8 (1–255), status u8 (:class:`NodeStatus`), acc i16[3],
gyr i16[3], mag i16[3] (raw counts of the node's part, sensor frame), temp i16 (part counts).

Host → hub command (6 bytes): ``5A A5``, version u8, command u8 (:class:`Command`), crc u16 of
bytes 2–3. A hub started in wait mode streams after START.
"""

from __future__ import annotations

import binascii
import functools
from enum import IntEnum, IntFlag

import numpy as np

SYNC = b"\xa5\x5a"
SYNC0, SYNC1 = 0xA5, 0x5A
VERSION = 1
HEADER_SIZE = 12
RECORD_SIZE = 22
CRC_SIZE = 2
MAX_NODES = 16
MIN_FRAME = HEADER_SIZE + CRC_SIZE
MAX_FRAME = HEADER_SIZE + RECORD_SIZE * MAX_NODES + CRC_SIZE
SEQ_MOD = 1 << 16
TIME_MOD = 1 << 32

COMMAND_SYNC = b"\x5a\xa5"
COMMAND_SIZE = 6


class NodeStatus(IntFlag):
    """Bits of a node record's status byte."""

    MAG_VALID = 0x01  # the mag fields hold a fresh magnetometer sample (else: absent this frame)
    TEMP_VALID = 0x02  # the temp field holds a reading
    ACC_SATURATED = 0x04  # an accelerometer axis is at the int16 limit
    GYR_SATURATED = 0x08
    MAG_SATURATED = 0x10
    NODE_ERROR = 0x20  # the hub could not read the node this frame; values are not valid


class Command(IntEnum):
    START = 1
    STOP = 2


RECORD_DTYPE = np.dtype(
    [
        ("node_id", "u1"),
        ("status", "u1"),
        ("acc", "<i2", (3,)),
        ("gyr", "<i2", (3,)),
        ("mag", "<i2", (3,)),
        ("temp", "<i2"),
    ]
)
assert RECORD_DTYPE.itemsize == RECORD_SIZE


def frame_size(n_nodes: int) -> int:
    """Bytes of a frame with ``n_nodes`` records."""
    return HEADER_SIZE + RECORD_SIZE * n_nodes + CRC_SIZE


@functools.cache
def frame_dtype(n_nodes: int) -> np.dtype:
    """A packed structured dtype of one whole frame with ``n_nodes`` records (made once per count)."""
    return np.dtype(
        [
            ("sync", "u1", (2,)),
            ("version", "u1"),
            ("hub_id", "u1"),
            ("seq", "<u2"),
            ("time_us", "<u4"),
            ("n_nodes", "u1"),
            ("flags", "u1"),
            ("records", RECORD_DTYPE, (n_nodes,)),
            ("crc", "<u2"),
        ]
    )


def crc16(data) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor); check("123456789") = 0x29B1."""
    return binascii.crc_hqx(data, 0xFFFF)


def encode_command(command: Command) -> bytes:
    body = bytes([VERSION, int(command)])
    return COMMAND_SYNC + body + crc16(body).to_bytes(2, "little")


def find_commands(data: bytes) -> list[Command]:
    """Every valid host → hub command in ``data`` (anything else is ignored)."""
    out = []
    i = data.find(COMMAND_SYNC)
    while 0 <= i <= len(data) - COMMAND_SIZE:
        body = data[i + 2 : i + 4]
        if body[0] == VERSION and crc16(body) == int.from_bytes(data[i + 4 : i + 6], "little"):
            try:
                out.append(Command(body[1]))
            except ValueError:
                pass
            i = data.find(COMMAND_SYNC, i + COMMAND_SIZE)
        else:
            i = data.find(COMMAND_SYNC, i + 1)
    return out
