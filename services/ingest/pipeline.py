"""Decoded hub frames → per-sensor batches of SI samples (no I/O; the service and the benchmark share it).

Counts become SI units by each node's part model (datasheet LSB), then the stored calibration is
applied where one is given (x = S⁻¹(y − b) per triad, imocap.core.calibration.triad). A magnetometer
or temperature field the frame marks absent becomes NaN; a record flagged NODE_ERROR is all NaN.
Samples are grouped per sensor into batches of ``batch_samples`` (a partial batch leaves when its
oldest sample has waited ``max_batch_latency_ms``).

Two paths with the same results (tests/services/ingest/test_ingest_fast_path.py holds outputs and state
equal on random and faulty streams). The general one, the reference, takes any records: flattened, grouped
by node with a sort. The frame path takes the live case: reads whose frames all carry the same known,
uncalibrated nodes in the same order (DecodedFrames.grid [F, K]); their records wait as they came, and a
whole batch is scaled [K, M, 3] at once and cut without grouping. Anything else (unknown or duplicate nodes,
a node missing or added, calibration, the BLE path, records of the general path still waiting) goes the
general way, which first turns the frames waiting into its own records.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from imocap.bus.codec import ImuSamples
from imocap.core.calibration.triad import SensorCalibration
from imocap.core.hub.decoder import DecodedFrames
from imocap.core.hub.protocol import RECORD_DTYPE, RECORD_SIZE, NodeStatus
from services.ingest.batches import COLUMNS, Batches, BatchWriter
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


class _Rows:
    """A dataclass of arrays with one row per item: rows taken, or several joined, all arrays alike."""

    def take(self, sel):
        return type(self)(*(getattr(self, f)[sel] for f in self.__dataclass_fields__))

    @classmethod
    def concat(cls, parts: list):
        if len(parts) == 1:
            return parts[0]
        return cls(*(np.concatenate([getattr(p, f) for p in parts]) for f in cls.__dataclass_fields__))


@dataclass
class _Records(_Rows):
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


@dataclass
class _Frames(_Rows):
    """Frames waiting for their batch on the frame path, as decoded: records [F, K] RECORD_DTYPE (the node
    list of ``_FramePlan``), t_ns, rx_ns, seq [F] of each frame."""

    records: np.ndarray
    t_ns: np.ndarray
    rx_ns: np.ndarray
    seq: np.ndarray


@dataclass
class _FramePlan:
    """One node list as frames carry it (all known, none twice, none calibrated), worked out once.

    index [K]: each record column's node (index into the pipeline's nodes); order [K]: the columns in node
    order (batches leave in node order); where: ``index``, or every node (a slice) when the list holds them
    all, for the per-node state; lsb [K, 1, 10]: the LSB of each of a record's ten values (acc, gyr, mag
    [3 each], temp) and temp_offset [K, 1] °C, in node order.
    """

    index: np.ndarray
    order: np.ndarray
    where: np.ndarray | slice
    lsb: np.ndarray
    temp_offset: np.ndarray
    layouts: dict[int, tuple[list[int], list[int]]] = field(default_factory=dict)

    def layout(self, per_node: int, batch_samples: int) -> tuple[list[int], list[int]]:
        """(node, counts) of ``per_node`` batches of each node, in node order."""
        got = self.layouts.get(per_node)
        if got is None:
            nodes = sorted(self.index.tolist())
            got = self.layouts[per_node] = (
                [k for k in nodes for _ in range(per_node)],
                [batch_samples] * (per_node * len(nodes)),
            )
        return got


class IngestPipeline:
    """Per-node scaling, calibration and batching. ``process(frames)`` → complete batches.

    A hub read usually holds one frame, one record per node; a batch completes every ``batch_samples``
    frames. So a read only counts its records per node and keeps them in counts; the records are scaled,
    calibrated and cut into batches, all nodes at once, when some node has a whole batch (or a partial one
    is due). The per-read cost is a few array operations whatever the number of nodes.

    ``batches(fr)`` and the ``*_batches`` flushes give the batches as columns (Batches, what the service
    encodes); ``process``, ``flush_due`` and ``flush_all`` the same as ImuSamples. ``fast=False``: the general
    path only (the tests' reference).
    """

    def __init__(
        self, cfg: IngestConfig, calibrations: dict[str, SensorCalibration] | None = None, *, fast: bool = True
    ) -> None:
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
        self.fast = fast
        self.writer = BatchWriter(self.nodes, [c is not None for c in self._cal])
        self._plans: dict[bytes, _FramePlan | None] = {}  # a frame's node ids → its plan (None: general path)
        self._frames: list[_Frames] = []  # the frame path's waiting frames (then _waiting is empty)
        self._frames_plan: _FramePlan | None = None
        self._frames_n = 0

    def calibrated(self, k: int) -> bool:
        return self._cal[k] is not None

    def process(self, fr: DecodedFrames) -> list[ImuSamples]:
        """Keep the records of ``fr``; return every batch that is complete now (scaled and calibrated)."""
        return self.writer.samples(self.batches(fr))

    def flush_due(self, now_ns: int) -> list[ImuSamples]:
        """Partial batches whose oldest sample has waited longer than max_batch_latency_ms."""
        return self.writer.samples(self.due_batches(now_ns))

    def flush_all(self) -> list[ImuSamples]:
        return self.writer.samples(self.all_batches())

    def batches(self, fr: DecodedFrames) -> Batches:
        """``process`` as columns: keep the records of ``fr``; the batches complete now."""
        if fr.n_records == 0:
            return _NONE
        if self.fast and fr.grid is not None and not self._waiting:
            plan = self._plan(fr.grid)
            if plan is not None and (not self._frames or plan is self._frames_plan):
                return self._take_frames(fr, plan)
        self._unframe()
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
        return self._emit(due, whole_only=True) if due.any() else _NONE

    def records_to_next_batch(self) -> int:
        """How many more records the nodes nearest a whole batch need (frames, when every frame holds every node)."""
        if not self._waiting:  # only the frame path's frames, if any, wait: each of its nodes has _frames_n
            return self.cfg.batch_samples - self._frames_n
        return int(self.cfg.batch_samples - (self._n.max() if self._n.size else 0))

    def due_batches(self, now_ns: int) -> Batches:
        """``flush_due`` as columns."""
        limit = int(self.cfg.max_batch_latency_ms * 1e6)
        if not self._waiting and (not self._frames or now_ns - int(self._frames[0].rx_ns[0]) < limit):
            return _NONE  # the frame path's nodes share their oldest record, the others have none: none due
        due = (self._n > 0) & (now_ns - self._oldest_rx >= limit)
        return self._emit(due, whole_only=False) if due.any() else _NONE

    def all_batches(self) -> Batches:
        """``flush_all`` as columns."""
        due = self._n > 0
        return self._emit(due, whole_only=False) if due.any() else _NONE

    # --- the frame path

    def _plan(self, grid: np.ndarray) -> _FramePlan | None:
        """The plan of frames ``grid`` [F, K] when all carry the same node list and it has one, else None."""
        F, K = grid.shape
        ids = grid.view(np.uint8).reshape(F, K * RECORD_SIZE)[:, _NODE_ID::RECORD_SIZE].tobytes()
        key = ids[:K]
        if ids != key * F:
            return None
        if key not in self._plans:
            self._plans[key] = self._make_plan(np.frombuffer(key, np.uint8))
        return self._plans[key]

    def _make_plan(self, ids: np.ndarray) -> _FramePlan | None:
        index = self._lut[ids]
        if (index < 0).any() or np.unique(index).shape[0] != index.shape[0] or any(self._cal[k] for k in index):
            return None
        order = np.argsort(index)
        by_node = index[order]
        every = by_node.tolist() == list(range(len(self.nodes)))
        lsb = np.concatenate([np.repeat(self._scale[by_node], 3, axis=1), self._temp[by_node, :1]], axis=1)
        return _FramePlan(index, order, slice(None) if every else index, lsb[:, None, :], self._temp[by_node, 1:])

    def _take_frames(self, fr: DecodedFrames, plan: _FramePlan) -> Batches:
        """``batches`` for frames that all carry ``plan``'s nodes, with nothing else waiting but such frames:
        each node has the same records waiting, so all reach a batch together (state as the general path)."""
        where, F = plan.where, fr.n_frames
        self.hub_id = int(fr.hub_id[-1])
        if not self._frames:
            self._oldest_rx[where] = fr.rx_ns[0]
        self.last_rx[where] = fr.rx_ns[-1]
        self.samples_in[where] += F
        self._frames.append(_Frames(fr.grid, fr.t_ns, fr.rx_ns, fr.seq))
        self._frames_plan = plan
        self._frames_n += F
        B = self.cfg.batch_samples
        m = self._frames_n // B * B
        self._frames_n -= m
        self._n[where] = self._frames_n  # what each of these nodes has waiting (the others: none)
        if m == 0:
            return _NONE
        frames = _Frames.concat(self._frames)
        if self._frames_n:
            self._frames = [frames.take(slice(m, None))]
            self._oldest_rx[where] = frames.rx_ns[m]
        else:
            self._frames = []
        return self._frame_batches(frames.take(slice(m)) if self._frames_n else frames, plan)

    def _frame_batches(self, frames: _Frames, plan: _FramePlan) -> Batches:
        """Whole batches of M frames of ``plan``'s nodes: the records' bytes [K, M, 22] in node order, their ten
        int16 values scaled by one product (as ``_si``), absent ones NaN by one mask (``_ABSENT``)."""
        F, K = frames.records.shape
        raw = frames.records.view(_RECORD_BYTES).T[plan.order].view(np.uint8).reshape(K, F, RECORD_SIZE)
        values = raw[:, :, _VALUES].view("<i2") * plan.lsb  # [K, M, 10]: acc, gyr, mag, temp
        status = raw[:, :, _STATUS]
        values[_ABSENT[status]] = np.nan
        temp = values[:, :, 9] + plan.temp_offset
        times = np.empty((3, K, F), np.int64)
        times[0], times[1], times[2] = frames.t_ns, frames.rx_ns, frames.seq
        node, counts = plan.layout(F // self.cfg.batch_samples, self.cfg.batch_samples)
        columns = {
            "t_ns": times[0].reshape(-1), "rx_ns": times[1].reshape(-1), "seq": times[2].reshape(-1).view(np.uint64),
            "acc": values[:, :, 0:3].reshape(-1, 3), "gyr": values[:, :, 3:6].reshape(-1, 3),
            "mag": values[:, :, 6:9].reshape(-1, 3), "temp": temp.reshape(-1),
            "status": status.reshape(-1).astype(np.uint32),
        }  # fmt: skip
        return Batches(node, counts, columns, self.hub_id)

    def _unframe(self) -> None:
        """The frame path's waiting frames as the general path's records (before it takes over)."""
        if not self._frames:
            return
        f, index = _Frames.concat(self._frames), self._frames_plan.index
        F, K = f.records.shape
        rec = f.records.reshape(-1)
        self._waiting.append(
            _Records(
                np.tile(index, F),
                np.repeat(f.t_ns, K),
                np.repeat(f.rx_ns, K),
                np.repeat(f.seq, K),
                rec["acc"],
                rec["gyr"],
                rec["mag"],
                rec["temp"],
                rec["status"],
            )  # fmt: skip
        )
        self._frames, self._frames_plan, self._frames_n = [], None, 0

    # --- the general path

    def _emit(self, due: np.ndarray, whole_only: bool) -> Batches:
        """Batches of the nodes in ``due`` [K] bool: whole ones only, or everything they have waiting.

        All nodes at once: the waiting records are grouped by node (stable, so each node's stay in stream
        order), each record's rank in its node says its batch (rank // batch_samples), and scaling and
        calibration run once over every record taken; only the batch objects are made per batch.
        """
        self._unframe()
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
            return _NONE
        pick, pick_node = order[picked], node[picked]
        cols = self._si(rec.take(pick), pick_node)
        batch_id = pick_node * (rec.node.shape[0] + 1) + rank[picked] // B
        starts = [0, *(np.flatnonzero(batch_id[1:] != batch_id[:-1]) + 1).tolist()]
        ends = [*starts[1:], pick.shape[0]]
        counts = [e - s for s, e in zip(starts, ends, strict=True)]
        out = Batches(pick_node[starts].tolist(), counts, dict(zip(COLUMNS, cols, strict=True)), self.hub_id)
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
        _mark_absent(st, acc, gyr, mag, temp)
        return r.t_ns, r.rx_ns, r.seq.astype(np.uint64), acc, gyr, mag, temp, st


_NONE = Batches()
#: Byte columns of a node record (RECORD_DTYPE): its node id, its status and its ten int16 values.
_RECORD_BYTES = np.dtype((np.void, RECORD_SIZE))  # a record as one item: moved as bytes, not field by field
_NODE_ID = RECORD_DTYPE.fields["node_id"][1]
_STATUS = RECORD_DTYPE.fields["status"][1]
_VALUES = slice(RECORD_DTYPE.fields["acc"][1], RECORD_SIZE)


def _mark_absent(status, acc, gyr, mag, temp) -> None:
    """NaN, in place, where ``status`` [...] says a field is absent (mag, temp) or the record is an error
    (everything); acc, gyr, mag [..., 3], temp [...]."""
    mag[(status & _MAG_VALID) == 0] = np.nan
    temp[(status & _TEMP_VALID) == 0] = np.nan
    err = (status & _NODE_ERROR) != 0
    if err.any():
        acc[err] = gyr[err] = mag[err] = np.nan
        temp[err] = np.nan


def _absent_table() -> np.ndarray:
    """[256, 10] bool: which of a record's ten values (acc, gyr, mag, temp) ``_mark_absent`` makes NaN, by status."""
    st = np.arange(256, dtype=np.uint32)
    values = np.zeros((256, 10))
    temp = np.zeros(256)
    _mark_absent(st, values[:, 0:3], values[:, 3:6], values[:, 6:9], temp)
    values[:, 9] = temp
    return np.isnan(values)


_ABSENT = _absent_table()
