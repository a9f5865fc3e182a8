"""A fusion tick of bundled sensors that stays in arrays: the raw bundle's columns in, the answer's bytes out.

A raw bundle (one ImuBundle per subject and tick) is kept whole until its tick, as a :class:`BundlePart`: the
bundle's columns (``imocap.bus.codec.ImuColumns``, [N, ...] with the batches one after another) and which of
its batches this replica owns. The live tick's usual shape: every message of the tick is such a part, one per
subject, all of its batches of the same length and of different sensors, every sensor already in the bank,
none calibrated here, nothing already published. Then the tick needs no object per sensor: the columns
reshape to the filter's [T, S, ...] inputs, one filter call (:meth:`SensorBank.step_arrays`) returns
sensor-major outputs, and those are written as each subject's OrientationBundle directly from columns
(:mod:`imocap.bus.columns`).

Any other tick (a sensor's first, a resumed or calibrated sensor, ragged or several messages, per-sensor
keys) takes the parts apart into per-sensor messages and goes the general way (``Fusion._process``), which is
the reference: the payloads are byte-equal (tests/services/fusion/test_column_tick.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from imocap.bus.codec import ImuColumns
from imocap.bus.columns import encode_bundle, orientation_head
from services.fusion.bank import SensorBank, SensorKey
from services.fusion.resume import Pending, Resume


@dataclass
class BundlePart:
    """One raw bundle's batches this replica owns: their ``rows`` in the bundle, their sensors (``keys``)."""

    bundle: ImuColumns
    rows: list[int]
    keys: list[SensorKey]
    recv_ns: int  # wall clock when the subscriber got it

    def __len__(self) -> int:
        """Its samples."""
        return sum(self.bundle.counts[r] for r in self.rows)

    def pending(self) -> list[tuple[SensorKey, Pending]]:
        """Its batches as per-sensor messages (for the general tick)."""
        return [(k, Pending(None, self.recv_ns, self.bundle, r)) for k, r in zip(self.keys, self.rows, strict=True)]


@dataclass
class Answer:
    """One subject's OrientationBundle of the tick, and what it says per sensor."""

    subject: str
    payload: bytes
    sensors: list[SensorKey]
    samples: int


class ColumnTick:
    """The tick in arrays, for one replica (its bank, its resume, its filter name)."""

    def __init__(self, bank: SensorBank, resume: Resume, filter_id: str, calibrated: set[str]) -> None:
        self.bank, self.resume, self.filter_id = bank, resume, filter_id
        self._calibrated_here = calibrated  # sensor names the replica calibrates itself: never this way
        self._heads: dict[SensorKey, bytes] = {}

    def fits(self, parts: list[BundlePart]) -> bool:
        """Whether the tick of ``parts`` (one per subject) can run in arrays."""
        n = parts[0].bundle.counts[parts[0].rows[0]] if parts[0].rows else 0
        index = self.bank.index
        for p in parts:
            counts = p.bundle.counts
            if any(counts[r] != n for r in p.rows) or any(k not in index for k in p.keys):
                return False
            if len(set(p.keys)) != len(p.keys):  # a sensor's two batches in one bundle: one after the other
                return False
            if self._calibrated_here and any(k[1] in self._calibrated_here and not p.bundle.meta[r]["calibrated"]
                                             for k, r in zip(p.keys, p.rows, strict=True)):  # fmt: skip
                return False
        return n > 0

    def run(self, parts: list[BundlePart]) -> list[Answer] | None:
        """Filter the tick of ``parts`` (checked by :meth:`fits`); returns each subject's answer, or None (nothing
        done) when some sample was already published (the general way drops it)."""
        ks = [k for p in parts for k in p.keys]
        S, T = len(ks), parts[0].bundle.counts[parts[0].rows[0]]
        cols = _columns(parts, ("t_ns", "rx_ns", "gyr", "acc", "mag"), T)
        t, rx = cols["t_ns"].reshape(S, T), cols["rx_ns"].reshape(S, T)
        if not self.resume.none_published(ks, t, rx):
            return None
        idx = np.fromiter((self.bank.index[k] for k in ks), dtype=np.intp, count=S)
        g, a, m = (np.ascontiguousarray(cols[f].reshape(S, T, 3).swapaxes(0, 1)) for f in ("gyr", "acc", "mag"))
        q, cov, bias, flags = self.bank.step_arrays(idx, g, a, m, np.ascontiguousarray(t.T))
        self.resume.published_rows(ks, rx.max(axis=1))
        out = {"t_ns": t, "q_world_from_sensor": q, "cov": cov, "gyr_bias": bias, "flags": flags, "rx_ns": rx}
        return [self._answer(subject, ks, rows, out, T) for subject, rows in _by_subject(ks).items()]

    def _answer(self, subject: str, ks: list[SensorKey], rows: np.ndarray | slice, out: dict, T: int) -> Answer:
        sensors = ks[rows] if isinstance(rows, slice) else [ks[i] for i in rows]
        heads = [self._head(k) for k in sensors]
        columns = {f: a[rows].reshape(len(sensors) * T, *a.shape[2:]) for f, a in out.items()}
        columns["flags"] = columns["flags"].astype(np.uint32)
        payload = encode_bundle("OrientationBatch", subject, heads, [T] * len(sensors), columns)
        return Answer(subject, payload, sensors, len(sensors) * T)

    def _head(self, k: SensorKey) -> bytes:
        h = self._heads.get(k)
        if h is None:
            h = self._heads[k] = orientation_head(k[0], k[1], filter=self.filter_id)
        return h


def _columns(parts: list[BundlePart], fields: tuple[str, ...], T: int) -> dict[str, np.ndarray]:
    """The columns of the parts' batches, in their order ([S·T, ...]): the bundle's own arrays when the tick is
    one whole bundle (the usual case), else gathered."""
    if len(parts) == 1 and len(parts[0].rows) == len(parts[0].bundle):
        return {f: parts[0].bundle.columns[f] for f in fields}
    where = [(p.bundle, p.bundle.starts[r]) for p in parts for r in p.rows]
    return {f: np.concatenate([b.columns[f][a : a + T] for b, a in where]) for f in fields}


def _by_subject(ks: list[SensorKey]) -> dict[str, np.ndarray | slice]:
    """Each subject's rows of ``ks``, in order of first appearance (a slice when they are together)."""
    subjects = [k[0] for k in ks]
    out: dict[str, list[int]] = {}
    for i, s in enumerate(subjects):
        out.setdefault(s, []).append(i)
    return {s: slice(r[0], r[-1] + 1) if r[-1] - r[0] + 1 == len(r) else np.array(r) for s, r in out.items()}
