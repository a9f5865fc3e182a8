"""BLE node packets: one node per connection, fixed-size notifications with their own sequence numbers.

A BIONIC node (nRF52832) on BLE sends notifications of exactly ``PACKET_SIZE`` = 94 bytes (ATT MTU ≥ 97):

| offset | size | field |
|---|---|---|
| 0 | 1 | magic ``B1`` (BLE packet format 1) |
| 1 | 1 | node_id |
| 2 | 2 | seq u16, +1 per packet, wraps |
| 4 | 4 | t0_us u32, node clock of the first sample, wraps |
| 8 | 2 | dt_us u16, sample period |
| 10 | 1 | n_valid, 1–4 samples used |
| 11 | 1 | mag_valid bit mask (bit k: sample k has a magnetometer reading) |
| 12 | 4×20 | samples: acc i16[3], gyr i16[3], mag i16[3], temp i16 (part counts) |
| 92 | 2 | CRC-16/CCITT-FALSE of bytes 0–91 |

A notification is one whole packet (BLE delivers them whole), so the decoder checks one packet at a
time: size, magic, n_valid, CRC; then the per-node sequence (:class:`~imocap.core.hub.timeline.Timeline`
per node, on packets) and expands the samples with hub-protocol status bits so that ingest treats
BLE nodes and wired hub nodes alike.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

import numpy as np

from imocap.core.hub.protocol import NodeStatus, crc16
from imocap.core.hub.timeline import Timeline

MAGIC = 0xB1
SAMPLES_PER_PACKET = 4
SAMPLE_SIZE = 20
HEADER = struct.Struct("<BBHIHBB")
PACKET_SIZE = HEADER.size + SAMPLES_PER_PACKET * SAMPLE_SIZE + 2
SAMPLE_DTYPE = np.dtype([("acc", "<i2", (3,)), ("gyr", "<i2", (3,)), ("mag", "<i2", (3,)), ("temp", "<i2")])
#: Nordic UART-like service/characteristic the node notifies on (a fixed choice of this project).
NOTIFY_CHARACTERISTIC = "6e400003-b5a3-f393-e0a9-e50e24dcca9e"


def encode_packet(*, node_id: int, seq: int, t0_us: int, dt_us: int, acc, gyr, mag, temp=None, mag_valid=None) -> bytes:
    """One packet of 1–4 samples: acc, gyr, mag [n, 3] int16 counts; temp [n]; mag_valid [n] bool."""
    acc = np.asarray(acc, dtype=np.int16).reshape(-1, 3)
    n = acc.shape[0]
    if not 1 <= n <= SAMPLES_PER_PACKET:
        raise ValueError(f"a BLE packet carries 1–{SAMPLES_PER_PACKET} samples, got {n}")
    s = np.zeros(SAMPLES_PER_PACKET, SAMPLE_DTYPE)
    s["acc"][:n] = acc
    s["gyr"][:n] = np.asarray(gyr, dtype=np.int16).reshape(n, 3)
    s["mag"][:n] = np.asarray(mag, dtype=np.int16).reshape(n, 3)
    if temp is not None:
        s["temp"][:n] = np.asarray(temp, dtype=np.int16).reshape(n)
    mv = np.ones(n, bool) if mag_valid is None else np.asarray(mag_valid, bool).reshape(n)
    mask = int(sum(1 << k for k in range(n) if mv[k]))
    body = HEADER.pack(MAGIC, node_id, seq & 0xFFFF, t0_us & 0xFFFFFFFF, dt_us, n, mask) + s.tobytes()
    return body + crc16(body).to_bytes(2, "little")


@dataclass
class BleStats:
    packets: int = 0
    bad_size: int = 0
    bad_magic: int = 0
    crc_errors: int = 0
    wrong_node: int = 0


@dataclass
class BleSamples:
    """Samples of one node from accepted packets: t_ns, seq (packet seq·4 + k), status [T]; acc/gyr/mag [T, 3]."""

    node_id: int
    t_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    seq: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    status: np.ndarray = field(default_factory=lambda: np.zeros(0, np.uint8))
    acc: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int16))
    gyr: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int16))
    mag: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int16))
    temp: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int16))


class BleNodeDecoder:
    """Decoder of one node's notifications. ``feed(packet, rx_ns)`` never raises."""

    def __init__(self, node_id: int) -> None:
        self.node_id = node_id
        self.stats = BleStats()
        self.timeline = Timeline()

    def feed(self, packet: bytes, rx_ns: int = 0) -> BleSamples:
        st = self.stats
        empty = BleSamples(self.node_id)
        packet = bytes(packet)
        if len(packet) != PACKET_SIZE:
            st.bad_size += 1
            return empty
        if packet[0] != MAGIC:
            st.bad_magic += 1
            return empty
        if crc16(packet[:-2]) != int.from_bytes(packet[-2:], "little"):
            st.crc_errors += 1
            return empty
        _, node, seq, t0, dt, n, mask = HEADER.unpack_from(packet)
        if node != self.node_id:
            st.wrong_node += 1
            return empty
        if not 1 <= n <= SAMPLES_PER_PACKET:
            st.bad_size += 1
            return empty
        st.packets += 1
        keep, useq, t_ns = self.timeline.step(seq, t0, rx_ns)
        if not keep:
            return empty
        s = np.frombuffer(packet, SAMPLE_DTYPE, count=SAMPLES_PER_PACKET, offset=HEADER.size)[:n]
        k = np.arange(n)
        status = np.full(n, int(NodeStatus.TEMP_VALID), np.uint8)
        status |= np.where((mask >> k) & 1, int(NodeStatus.MAG_VALID), 0).astype(np.uint8)
        return BleSamples(
            node_id=self.node_id,
            t_ns=t_ns + k * dt * 1000,
            seq=useq * SAMPLES_PER_PACKET + k,
            status=status,
            acc=s["acc"].copy(),
            gyr=s["gyr"].copy(),
            mag=s["mag"].copy(),
            temp=s["temp"].copy(),
        )
