"""Decoded hub frames → per-sensor batches of SI samples (no I/O; the service and the benchmark share it).

Counts become SI units by each node's part model (datasheet LSB), then the stored calibration is
applied where one is given (x = S⁻¹(y − b) per triad, imocap.core.calibration.triad). A magnetometer
or temperature field the frame marks absent becomes NaN; a record flagged NODE_ERROR is all NaN.
Samples are grouped per sensor into batches of ``batch_samples`` (a partial batch leaves when its
oldest sample has waited ``max_batch_latency_ms``).
"""

from __future__ import annotations

from dataclasses import dataclass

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


_MAG_VALID = int(NodeStatus.MAG_VALID)  # plain ints: an IntFlag member costs an enum lookup per use
_TEMP_VALID = int(NodeStatus.TEMP_VALID)
_NODE_ERROR = int(NodeStatus.NODE_ERROR)


@dataclass
class _Records:
    """Node records waiting for their batch, in stream order, still in counts: node [R] (index into the
    pipeline's nodes), t_ns, rx_ns, seq [R] (of each record's frame), acc, gyr, mag [R, 3] int16, temp, status [R]."""

    node: np.ndarray
    t_ns: np.ndarray
    rx_ns: np.ndarray
    seq: np.ndarray
    acc: np.ndarray
    gyr: np.ndarray
    mag: np.ndarray
    temp: np.ndarray
    status: np.ndarray

    def take(self, sel) -> _Records:
        return _Records(*(getattr(self, f)[sel] for f in self.__dataclass_fields__))

    @staticmethod
    def concat(parts: list[_Records]) -> _Records:
        if len(parts) == 1:
            return parts[0]
        return _Records(*(np.concatenate([getattr(p, f) for p in parts]) for f in _Records.__dataclass_fields__))


class IngestPipeline:
    """Per-node scaling, calibration and batching. ``process(frames)`` → complete batches.

    A hub read usually holds one frame, one record per node; a batch completes every ``batch_samples``
    frames. So a read only counts its records per node and keeps them in counts; the records are scaled,
    calibrated and cut into batches, all nodes at once, when some node has a whole batch (or a partial one
    is due). The per-read cost is a few array operations whatever the number of nodes.
    """

    def __init__(self, cfg: IngestConfig, calibrations: dict[str, SensorCalibration] | None = None) -> None:
        self.cfg = cfg
        self.nodes: list[NodeConfig] = [cfg.nodes[k] for k in sorted(cfg.nodes)]
        self._lut = np.full(256, -1, np.int64)
        for i, n in enumerate(self.nodes):
            self._lut[n.node_id] = i
        cal = calibrations or {}
        self._cal = [_triads(cal.get(n.sensor)) for n in self.nodes]
        self._any_cal = any(c is not None for c in self._cal)
        self._scale = np.array([[n.part.acc_lsb, n.part.gyr_lsb, n.part.mag_lsb] for n in self.nodes])
        self._temp = np.array([[n.part.temp_lsb, n.part.temp_offset] for n in self.nodes])
        K = len(self.nodes)
        self._waiting: list[_Records] = []
        self._n = np.zeros(K, np.int64)  # records waiting per node
        self._oldest_rx = np.zeros(K, np.int64)  # receive time of each node's oldest waiting record
        self.samples_in = np.zeros(K, np.int64)
        self.unknown_records = 0
        self.unknown_nodes: set[int] = set()
        self.last_rx = np.zeros(K, np.int64)  # receive time of each node's latest record
        self.hub_id = 0

    def calibrated(self, k: int) -> bool:
        return self._cal[k] is not None

    def process(self, fr: DecodedFrames) -> list[ImuSamples]:
        """Keep the records of ``fr``; return every batch that is complete now (scaled and calibrated)."""
        if fr.n_records == 0:
            return []
        self.hub_id = int(fr.hub_id[-1])
        idx = self._lut[fr.node_id]
        known = idx >= 0
        if not known.all():
            self.unknown_records += int((~known).sum())
            self.unknown_nodes.update(np.unique(fr.node_id[~known]).tolist())
            if not known.any():
                return []
        f = fr.frame if known.all() else fr.frame[known]
        sel = slice(None) if known.all() else known
        rec = _Records(
            idx[sel], fr.t_ns[f], fr.rx_ns[f], fr.seq[f], fr.acc[sel], fr.gyr[sel], fr.mag[sel], fr.temp[sel],
            fr.status[sel],
        )  # fmt: skip
        counts = np.bincount(rec.node, minlength=len(self.nodes))
        present = counts > 0
        nodes, first = np.unique(rec.node, return_index=True)
        fresh = self._n[nodes] == 0
        self._oldest_rx[nodes[fresh]] = rec.rx_ns[first[fresh]]
        last = rec.node.shape[0] - 1 - np.unique(rec.node[::-1], return_index=True)[1]
        self.last_rx[nodes] = rec.rx_ns[last]
        self._n += counts
        self.samples_in += counts
        self._waiting.append(rec)
        due = present & (self._n >= self.cfg.batch_samples)
        return self._emit(due, whole_only=True) if due.any() else []

    def records_to_next_batch(self) -> int:
        """How many more records the nodes nearest a whole batch need (frames, when every frame holds every node)."""
        return int(self.cfg.batch_samples - (self._n.max() if self._n.size else 0))

    def flush_due(self, now_ns: int) -> list[ImuSamples]:
        """Partial batches whose oldest sample has waited longer than max_batch_latency_ms."""
        limit = int(self.cfg.max_batch_latency_ms * 1e6)
        due = (self._n > 0) & (now_ns - self._oldest_rx >= limit)
        return self._emit(due, whole_only=False) if due.any() else []

    def flush_all(self) -> list[ImuSamples]:
        due = self._n > 0
        return self._emit(due, whole_only=False) if due.any() else []

    def _emit(self, due: np.ndarray, whole_only: bool) -> list[ImuSamples]:
        """Batches of the nodes in ``due`` [K] bool: whole ones only, or everything they have waiting.

        All nodes at once: the waiting records are grouped by node (stable, so each node's stay in stream
        order), each record's rank in its node says its batch (rank // batch_samples), and scaling and
        calibration run once over every record taken; only the batch objects are made per batch.
        """
        rec = _Records.concat(self._waiting)
        B = self.cfg.batch_samples
        K = len(self.nodes)
        take_n = np.where(due, (self._n // B) * B if whole_only else self._n, 0)
        order = np.argsort(rec.node, kind="stable")
        node = rec.node[order]
        group_start = np.zeros(K + 1, np.int64)
        np.cumsum(np.bincount(node, minlength=K), out=group_start[1:])
        rank = np.arange(node.shape[0]) - group_start[node]
        picked = rank < take_n[node]
        if not picked.any():
            return []
        pick, pick_node = order[picked], node[picked]
        cols = self._si(rec.take(pick), pick_node)
        batch_id = pick_node * (rec.node.shape[0] + 1) + rank[picked] // B
        starts = [0, *(np.flatnonzero(batch_id[1:] != batch_id[:-1]) + 1).tolist()]
        ends = [*starts[1:], pick.shape[0]]
        out = [self._batch(k, cols, s, e) for k, s, e in zip(pick_node[starts].tolist(), starts, ends, strict=True)]
        self._n -= take_n
        if pick.shape[0] == rec.node.shape[0]:
            self._waiting = []
        else:
            keep = np.ones(rec.node.shape[0], bool)
            keep[pick] = False
            rest = rec.take(keep)
            self._waiting = [rest]
            nodes, first = np.unique(rest.node, return_index=True)
            self._oldest_rx[nodes] = rest.rx_ns[first]
        return out

    def _si(self, r: _Records, node: np.ndarray) -> tuple[np.ndarray, ...]:
        """Records grouped by node (``node`` [R], each node's records together) in SI units, calibrated, NaN
        where absent: t, rx, seq, acc, gyr, mag, temp, status. Scaling runs over all nodes at once; a
        calibration runs per calibrated node on its rows (the same arithmetic as for that node alone)."""
        st = r.status.astype(np.uint32)
        scale = self._scale[node]
        acc = r.acc * scale[:, 0:1]
        gyr = r.gyr * scale[:, 1:2]
        mag = r.mag * scale[:, 2:3]
        tc = self._temp[node]
        temp = r.temp * tc[:, 0] + tc[:, 1]
        if self._any_cal:
            starts = np.flatnonzero(np.r_[True, node[1:] != node[:-1]])
            for s, e in zip(starts.tolist(), [*starts[1:].tolist(), node.shape[0]], strict=True):
                cal = self._cal[int(node[s])]
                if cal is not None:
                    acc[s:e] = (acc[s:e] - cal[0].b) @ cal[0].S_inv_T
                    gyr[s:e] = (gyr[s:e] - cal[1].b) @ cal[1].S_inv_T
                    mag[s:e] = (mag[s:e] - cal[2].b) @ cal[2].S_inv_T
        mag[(st & _MAG_VALID) == 0] = np.nan
        temp[(st & _TEMP_VALID) == 0] = np.nan
        err = (st & _NODE_ERROR) != 0
        if err.any():
            acc[err] = gyr[err] = mag[err] = np.nan
            temp[err] = np.nan
        return r.t_ns, r.rx_ns, r.seq.astype(np.uint64), acc, gyr, mag, temp, st

    def _batch(self, k: int, cols: tuple[np.ndarray, ...], s: int, e: int) -> ImuSamples:
        t, rx, seq, acc, gyr, mag, temp, st = (c[s:e] for c in cols)
        node = self.nodes[k]
        return ImuSamples(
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
