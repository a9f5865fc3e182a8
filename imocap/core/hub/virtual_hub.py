"""A virtual hub: a Recording (synthetic or real signals in SI units) → hub frames, chunk by chunk.

Frame i is the hub's sample instant ``i / rate_hz``; its node records sample the recording at the
nearest earlier sample (the recording loops when it is shorter than the run). Counts are the
part's datasheet scaling, saturated at int16 (:mod:`parts`). The magnetometer is sampled every
``mag_divider``-th frame (BIONIC: 1 kHz inertial, 500 Hz magnetic) and marked absent otherwise;
a recording that already has NaN magnetometer samples (its own magnetometer rate) keeps its pattern.
Scheduled faults: a node dropping out for a while (its record is left out of the frames) and
hub clock jumps (the timestamp jumps; sample instants do not).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from imocap.core.hub.frame import encode_frames
from imocap.core.hub.parts import DEFAULT_PART, part_model
from imocap.core.hub.protocol import MAX_NODES, NodeStatus, frame_size
from imocap.core.recording import Recording


@dataclass(frozen=True)
class Dropout:
    node_id: int
    start_s: float
    duration_s: float


@dataclass(frozen=True)
class ClockJump:
    at_s: float
    jump_s: float  # added to the hub timestamp from at_s on (negative: backwards)


@dataclass(frozen=True)
class VirtualHubConfig:
    rate_hz: float = 1000.0
    n_nodes: int | None = None  # default: one node per recording sensor
    part: str = DEFAULT_PART
    acc_range_g: int = 16
    gyr_range_dps: int = 2000
    mag_divider: int = 2
    hub_id: int = 1
    first_seq: int = 0
    start_time_us: int = 0
    dropouts: tuple[Dropout, ...] = ()
    clock_jumps: tuple[ClockJump, ...] = ()


@dataclass(frozen=True)
class NodeSpec:
    node_id: int
    sensor: str
    source: int  # sensor index in the recording


@dataclass
class Chunk:
    """Encoded frames ``first … first+n−1``: ``data[offsets[k]:offsets[k+1]]`` is frame ``first+k``."""

    first: int
    data: bytes
    offsets: np.ndarray = field(default_factory=lambda: np.zeros(1, np.int64))

    @property
    def n(self) -> int:
        return int(self.offsets.shape[0] - 1)


def node_specs(sensors: list[str], n_nodes: int | None = None) -> list[NodeSpec]:
    """Node ids 1…N on the recording's sensors; nodes beyond the sensors reuse them as ``nodeNN``."""
    S = len(sensors)
    N = S if n_nodes is None else int(n_nodes)
    if not 1 <= N <= MAX_NODES:
        raise ValueError(f"a hub has 1–{MAX_NODES} nodes, got {N}")
    return [NodeSpec(i + 1, sensors[i] if i < S else f"node{i + 1:02d}", i % S) for i in range(N)]


class VirtualHub:
    """Frames from a recording; see the module docstring."""

    def __init__(self, recording: Recording, config: VirtualHubConfig = VirtualHubConfig()) -> None:
        if not 1.0 <= config.rate_hz <= 10_000.0:
            raise ValueError(f"hub rate {config.rate_hz} Hz is outside 1–10000 Hz")
        if config.mag_divider < 1:
            raise ValueError("mag_divider must be ≥ 1")
        self.rec = recording
        self.cfg = config
        self.part = part_model(config.part, config.acc_range_g, config.gyr_range_dps)
        self.nodes = node_specs(recording.sensors, config.n_nodes)
        self.node_ids = np.array([n.node_id for n in self.nodes])
        src = [n.source for n in self.nodes]
        temp = recording.temp if recording.temp is not None else np.full(recording.acc.shape[:2], 30.0)
        acc, gyr, mag, tc, sat = self.part.counts(
            recording.acc[:, src], recording.gyr[:, src], recording.mag[:, src], temp[:, src]
        )
        status = np.full(acc.shape[:2], int(NodeStatus.TEMP_VALID), np.uint8)
        status |= np.where(sat[0], int(NodeStatus.ACC_SATURATED), 0).astype(np.uint8)
        status |= np.where(sat[1], int(NodeStatus.GYR_SATURATED), 0).astype(np.uint8)
        status |= np.where(sat[2], int(NodeStatus.MAG_SATURATED), 0).astype(np.uint8)
        self._acc, self._gyr, self._mag, self._temp, self._status = acc, gyr, mag, tc, status
        self._mag_nan = np.isnan(recording.mag[:, src]).any(axis=-1)
        self._mag_has_rate = bool(self._mag_nan.any())

    def frame_time_us(self, i: np.ndarray) -> np.ndarray:
        """True sample instant of frames ``i`` in µs since the hub started (no clock jumps)."""
        return np.rint(np.asarray(i, dtype=np.float64) * (1e6 / self.cfg.rate_hz)).astype(np.int64)

    def source_index(self, i: np.ndarray) -> np.ndarray:
        """Recording sample used by frames ``i`` (looping)."""
        t_s = np.asarray(i, dtype=np.float64) / self.cfg.rate_hz
        return np.floor(t_s * self.rec.rate_hz + 1e-9).astype(np.int64) % self.rec.n_samples

    def active(self, i: np.ndarray) -> np.ndarray:
        """[n, N] bool: node present in frame i (False during its dropout)."""
        t_s = np.asarray(i, dtype=np.float64)[:, None] / self.cfg.rate_hz
        act = np.ones((t_s.shape[0], len(self.nodes)), bool)
        for d in self.cfg.dropouts:
            k = np.flatnonzero(self.node_ids == d.node_id)
            if k.size:
                act[:, k[0]] &= ~((t_s[:, 0] >= d.start_s) & (t_s[:, 0] < d.start_s + d.duration_s))
        return act

    def chunk(self, first: int, n: int) -> Chunk:
        """Encode frames ``first … first+n−1``."""
        i = np.arange(first, first + n, dtype=np.int64)
        j = self.source_index(i)
        t_us = self.cfg.start_time_us + self.frame_time_us(i)
        for cj in self.cfg.clock_jumps:
            t_us = t_us + np.where(i / self.cfg.rate_hz >= cj.at_s, int(round(cj.jump_s * 1e6)), 0)
        status = self._status[j].copy()
        if self._mag_has_rate:  # the recording already samples mag at its own rate (NaN between)
            mag_ok = ~self._mag_nan[j]
        else:
            mag_ok = ((i % self.cfg.mag_divider) == 0)[:, None] & ~self._mag_nan[j]
        status |= np.where(mag_ok, int(NodeStatus.MAG_VALID), 0).astype(np.uint8)
        mag = np.where(mag_ok[..., None], self._mag[j], 0)
        act = self.active(i)
        seq = self.cfg.first_seq + i
        args = dict(acc=self._acc[j], gyr=self._gyr[j], mag=mag, temp=self._temp[j], status=status)
        if act.all():
            frames = encode_frames(seq=seq, time_us=t_us, node_ids=self.node_ids, hub_id=self.cfg.hub_id, **args)
            offsets = np.arange(n + 1, dtype=np.int64) * frame_size(len(self.nodes))
            return Chunk(first, frames.tobytes(), offsets)
        # split into runs of frames with the same set of active nodes
        parts, sizes = [], []
        start = 0
        for k in range(1, n + 1):
            if k == n or not np.array_equal(act[k], act[start]):
                sel = slice(start, k)
                cols = act[start]
                frames = encode_frames(
                    seq=seq[sel],
                    time_us=t_us[sel],
                    node_ids=self.node_ids[cols],
                    hub_id=self.cfg.hub_id,
                    **{name: a[sel][:, cols] for name, a in args.items()},
                )
                parts.append(frames.tobytes())
                sizes += [frame_size(int(cols.sum()))] * (k - start)
                start = k
        offsets = np.concatenate(([0], np.cumsum(sizes))).astype(np.int64)
        return Chunk(first, b"".join(parts), offsets)

    def ingest_nodes(self, subject: str) -> dict[str, dict]:
        """The ``nodes`` section of an ingest configuration that matches this hub."""
        return {
            str(n.node_id): {
                "subject": subject,
                "sensor": n.sensor,
                "site": self.rec.sensors[n.source],
                "part": self.part.name,
                "acc_range_g": self.part.acc_range_g,
                "gyr_range_dps": self.part.gyr_range_dps,
            }
            for n in self.nodes
        }
