"""A fusion tick of bundled sensors that stays in arrays: the raw bundle's columns in, the answer's bytes out.

The live tick's usual shape: every sensor of the tick came in a raw bundle (one ImuBundle per subject and
tick), one message each with the same number of samples, every sensor already in the bank, none calibrated
here, nothing already published. Then the tick needs no object per sensor: the bundle's columns
(``imocap.bus.codec.ImuColumns``, [N, ...] with the batches one after another) reshape to the filter's
[T, S, ...] inputs, one filter call (:meth:`SensorBank.step_arrays`) returns sensor-major outputs, and those
are written as each subject's OrientationBundle directly from columns (:mod:`imocap.bus.columns`).

Any other tick (a sensor's first, a resumed or calibrated sensor, ragged or several messages, per-sensor
keys) goes the general way (``Fusion._process``), which is the reference: the payloads are byte-equal
(tests/services/fusion/test_column_tick.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from imocap.bus.columns import encode_bundle, orientation_head
from services.fusion.bank import SensorBank, SensorKey
from services.fusion.resume import Pending, Resume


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

    def plan(self, batch: dict[SensorKey, list[Pending]]) -> list[Pending] | None:
        """The tick's messages in sensor order when the tick can run in arrays, else None."""
        first = []
        for k, msgs in batch.items():
            if len(msgs) != 1 or msgs[0].bundle is None or k not in self.bank.index:
                return None
            first.append(msgs[0])
        if not first:
            return None
        n = len(first[0])
        if any(len(m) != n for m in first):
            return None
        if self._calibrated_here and any(k[1] in self._calibrated_here and not m.bundle.meta[m.row]["calibrated"]
                                         for k, m in zip(batch, first, strict=True)):  # fmt: skip
            return None
        return first

    def run(self, ks: list[SensorKey], msgs: list[Pending]) -> list[Answer] | None:
        """Filter the tick (``ks`` [S] and their one message each, from :meth:`plan`); returns each subject's
        answer, or None (nothing done) when some sample was already published (the general way drops it)."""
        S, T = len(ks), len(msgs[0])
        cols = _rows(msgs, ("t_ns", "rx_ns", "gyr", "acc", "mag"), T)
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


def _rows(msgs: list[Pending], fields: tuple[str, ...], T: int) -> dict[str, np.ndarray]:
    """The columns of ``msgs``' batches, in their order ([S·T, ...]): the bundle's own arrays when the messages
    are all of one bundle's batches in order, else gathered."""
    b0 = msgs[0].bundle
    if all(m.bundle is b0 for m in msgs) and [m.row for m in msgs] == list(range(len(b0))):
        return {f: b0.columns[f] for f in fields}
    starts = [m.bundle.starts[m.row] for m in msgs]
    return {f: np.concatenate([m.bundle.columns[f][a : a + T] for m, a in zip(msgs, starts, strict=True)])
            for f in fields}  # fmt: skip


def _by_subject(ks: list[SensorKey]) -> dict[str, np.ndarray | slice]:
    """Each subject's rows of ``ks``, in order of first appearance (a slice when they are together)."""
    subjects = [k[0] for k in ks]
    out: dict[str, list[int]] = {}
    for i, s in enumerate(subjects):
        out.setdefault(s, []).append(i)
    return {s: slice(r[0], r[-1] + 1) if r[-1] - r[0] + 1 == len(r) else np.array(r) for s, r in out.items()}
