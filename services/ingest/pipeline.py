"""Decoded hub frames → per-sensor batches of SI samples (no I/O; the service and the benchmark share it).

Counts become SI units by each node's part model (datasheet LSB), then the stored calibration is
applied where one is given (x = S⁻¹(y − b) per triad, imocap.core.calibration.triad). A magnetometer
or temperature field the frame marks absent becomes NaN; a record flagged NODE_ERROR is all NaN.
Samples are grouped per sensor into batches of ``batch_samples`` (a partial batch leaves when its
oldest sample has waited ``max_batch_latency_ms``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from imocap.bus.codec import ImuSamples
from imocap.core.calibration.triad import SensorCalibration
from imocap.core.hub.decoder import DecodedFrames
from imocap.core.hub.protocol import NodeStatus
from services.ingest.config import IngestConfig, NodeConfig


@dataclass
class _Triad:
    S_inv_T: np.ndarray  # [3, 3], so that x = (y − b) @ S_inv_T
    b: np.ndarray


def _triads(cal: SensorCalibration | None) -> tuple[_Triad, _Triad, _Triad] | None:
    if cal is None:
        return None
    return tuple(_Triad(np.linalg.inv(t.S).T, t.b) for t in (cal.acc, cal.gyr, cal.mag))


@dataclass
class _Pending:
    parts: list[tuple[np.ndarray, ...]] = field(default_factory=list)
    n: int = 0
    oldest_rx: int = 0


_FIELDS = ("t_ns", "rx_ns", "seq", "acc", "gyr", "mag", "temp", "status")


class IngestPipeline:
    """Per-node scaling, calibration and batching. ``process(frames)`` → complete batches."""

    def __init__(self, cfg: IngestConfig, calibrations: dict[str, SensorCalibration] | None = None) -> None:
        self.cfg = cfg
        self.nodes: list[NodeConfig] = [cfg.nodes[k] for k in sorted(cfg.nodes)]
        self._lut = np.full(256, -1, np.int64)
        for i, n in enumerate(self.nodes):
            self._lut[n.node_id] = i
        cal = calibrations or {}
        self._cal = [_triads(cal.get(n.sensor)) for n in self.nodes]
        self._scale = np.array([[n.part.acc_lsb, n.part.gyr_lsb, n.part.mag_lsb] for n in self.nodes])
        self._temp = np.array([[n.part.temp_lsb, n.part.temp_offset] for n in self.nodes])
        self._pending = [_Pending() for _ in self.nodes]
        self.samples_in = np.zeros(len(self.nodes), np.int64)
        self.unknown_records = 0
        self.unknown_nodes: set[int] = set()
        self.last_rx = np.zeros(len(self.nodes), np.int64)  # receive time of each node's latest record
        self.hub_id = 0

    def calibrated(self, k: int) -> bool:
        return self._cal[k] is not None

    def process(self, fr: DecodedFrames) -> list[ImuSamples]:
        """Scale and calibrate the records of ``fr``; return every batch that is complete now."""
        if fr.n_records == 0:
            return []
        self.hub_id = int(fr.hub_id[-1])
        idx = self._lut[fr.node_id]
        unknown = idx < 0
        if unknown.any():
            self.unknown_records += int(unknown.sum())
            self.unknown_nodes.update(np.unique(fr.node_id[unknown]).tolist())
        out: list[ImuSamples] = []
        present = np.unique(idx[~unknown])
        for k in present.tolist():
            sel = np.flatnonzero(idx == k)
            f = fr.frame[sel]
            st = fr.status[sel].astype(np.uint32)
            sa, sg, sm = self._scale[k]
            acc = fr.acc[sel] * sa
            gyr = fr.gyr[sel] * sg
            mag = fr.mag[sel] * sm
            temp = fr.temp[sel] * self._temp[k, 0] + self._temp[k, 1]
            cal = self._cal[k]
            if cal is not None:
                acc = (acc - cal[0].b) @ cal[0].S_inv_T
                gyr = (gyr - cal[1].b) @ cal[1].S_inv_T
                mag = (mag - cal[2].b) @ cal[2].S_inv_T
            mag[(st & NodeStatus.MAG_VALID) == 0] = np.nan
            temp[(st & NodeStatus.TEMP_VALID) == 0] = np.nan
            err = (st & NodeStatus.NODE_ERROR) != 0
            if err.any():
                acc[err] = gyr[err] = mag[err] = np.nan
                temp[err] = np.nan
            rx = fr.rx_ns[f]
            self.samples_in[k] += sel.shape[0]
            self.last_rx[k] = int(rx[-1])
            p = self._pending[k]
            if p.n == 0:
                p.oldest_rx = int(rx[0])
            p.parts.append((fr.t_ns[f], rx, fr.seq[f].astype(np.uint64), acc, gyr, mag, temp, st))
            p.n += sel.shape[0]
            if p.n >= self.cfg.batch_samples:
                out.extend(self._emit(k, whole_only=True))
        return out

    def flush_due(self, now_ns: int) -> list[ImuSamples]:
        """Partial batches whose oldest sample has waited longer than max_batch_latency_ms."""
        limit = int(self.cfg.max_batch_latency_ms * 1e6)
        out = []
        for k, p in enumerate(self._pending):
            if p.n and now_ns - p.oldest_rx >= limit:
                out.extend(self._emit(k, whole_only=False))
        return out

    def flush_all(self) -> list[ImuSamples]:
        out = []
        for k, p in enumerate(self._pending):
            if p.n:
                out.extend(self._emit(k, whole_only=False))
        return out

    def _emit(self, k: int, whole_only: bool) -> list[ImuSamples]:
        p = self._pending[k]
        cols = [np.concatenate([part[i] for part in p.parts]) for i in range(len(_FIELDS))]
        B = self.cfg.batch_samples
        n = p.n
        stop = (n // B) * B if whole_only else n
        node = self.nodes[k]
        out = []
        for s in range(0, stop, B):
            e = min(s + B, stop)
            t, rx, seq, acc, gyr, mag, temp, st = (c[s:e] for c in cols)
            out.append(
                ImuSamples(
                    subject=node.subject,
                    sensor=node.sensor,
                    t_ns=t,
                    acc=acc,
                    gyr=gyr,
                    mag=mag,
                    temp=temp,
                    status=st,
                    rx_ns=rx,
                    seq=seq,
                    node_id=node.node_id,
                    hub_id=self.hub_id,
                    part=node.part.name,
                    calibrated=self._cal[k] is not None,
                )
            )
        rest = n - stop
        if rest:
            p.parts = [tuple(c[stop:] for c in cols)]
            p.n = rest
            p.oldest_rx = int(cols[1][stop])
        else:
            p.parts, p.n = [], 0
        return out
