"""What a fusion replica knows of earlier runs, sensor by sensor: where to resume, what not to publish twice,
and the saving of new checkpoints. No bus here: the service hands in the raw messages and, for a gap after a
checkpoint, a function that fetches the raw cache (services/fusion/README.md, "Restart and resume").

For each sensor the replica meets:

1. :meth:`Resume.unpublished` drops the samples at or before the sensor's mark (what an earlier run
   published: the raw history replayed after a restart, or a message delivered twice);
2. :meth:`Resume.start` fills a gap after the checkpoint from the raw cache, decides (checkpoint.decide)
   whether to resume the saved state or initialise one, and returns the state, the messages to fuse and
   the event that says which;
3. after publishing, :meth:`Resume.published` keeps the newest receive time, and :meth:`Resume.save_all`
   writes the checkpoint of every sensor whose state moved (about once a second, and at SIGTERM).
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from imocap.bus.codec import Event, ImuColumns, ImuSamples
from imocap.bus.service import Counters
from imocap.core.fusion.params import Ekf2Params
from imocap.core.fusion.state import Ekf2State
from services.fusion import checkpoint as ckpt
from services.fusion.bank import SensorBank, SensorKey
from services.fusion.config import FusionConfig

log = logging.getLogger("imocap.fusion")

_NEVER = np.iinfo(np.int64).max  # a mark without a receive time covers samples received at any time

#: fetch(key, mark, before_t_ns) → raw batches of the sensor from the ingest's recovery cache, any order.
FetchGap = Callable[[SensorKey, ckpt.Mark, int], list[ImuSamples]]


class Pending:
    """One received raw message, waiting for its tick. A bundled one is kept as where its samples are in the
    bundle's columns (``bundle``, batch ``row``), for a tick that stays in arrays (services/fusion/column_tick.py);
    its ``batch`` (views of those columns) is made only when asked for."""

    __slots__ = ("_batch", "recv_ns", "bundle", "row")

    def __init__(self, batch: ImuSamples | None, recv_ns: int, bundle: ImuColumns | None = None, row: int = 0) -> None:
        if batch is None and bundle is None:
            raise ValueError("Pending: a batch or a bundle's row")
        self._batch, self.recv_ns, self.bundle, self.row = batch, recv_ns, bundle, row

    @property
    def batch(self) -> ImuSamples:
        if self._batch is None:
            self._batch = self.bundle.sample(self.row)
        return self._batch

    @property
    def sensor(self) -> str:
        return self._batch.sensor if self._batch is not None else self.bundle.meta[self.row]["sensor"]

    def __len__(self) -> int:
        """Its samples."""
        return len(self._batch) if self._batch is not None else self.bundle.counts[self.row]


def take_samples(b: ImuSamples, keep: np.ndarray) -> ImuSamples:
    """The samples of ``b`` where ``keep`` [T] is true."""
    arrays = ("t_ns", "acc", "gyr", "mag", "temp", "status", "rx_ns", "seq")
    return replace(b, **{a: getattr(b, a)[keep] for a in arrays if getattr(b, a) is not None})


def estimate_rate_hz(t_ns: np.ndarray) -> float | None:
    """Nominal rate from a stream's first time stamps: 1 / median positive step; None if there is none."""
    d = np.diff(np.asarray(t_ns, dtype=np.int64))
    d = d[d > 0]
    return float(1e9 / np.median(d)) if d.size else None


def after_mark(batches: list[ImuSamples], mark: ckpt.Mark, before_t_ns: int) -> list[ImuSamples]:
    """The samples of ``batches`` (a cache's answer: any order, caches may overlap) after ``mark`` and before
    ``before_t_ns``, in strictly increasing hub time."""
    kept = []
    for b in batches:
        keep = ~mark.covers(b.t_ns, b.rx_ns) & (b.t_ns < before_t_ns)
        if keep.any():
            kept.append(b if keep.all() else take_samples(b, keep))
    kept.sort(key=lambda b: int(b.t_ns[0]))
    out, last = [], mark.t_ns
    for b in kept:
        keep = b.t_ns > last
        if keep.any():
            b = b if keep.all() else take_samples(b, keep)
            out.append(b)
            last = int(b.t_ns[-1])
    return out


@dataclass(frozen=True)
class Start:
    """How one sensor's filter starts: its state, the messages to fuse first, and what to say about it."""

    key: SensorKey
    state: Ekf2State
    msgs: list[Pending]
    rate_hz: float
    action: str  # "resumed", "initialised" or "reinitialised"
    decision: ckpt.Decision
    had_checkpoint: bool

    @property
    def event_kind(self) -> int:
        return {"resumed": Event.FILTER_RESUMED, "initialised": Event.FILTER_INITIALISED}.get(
            self.action, Event.FILTER_REINITIALISED
        )

    @property
    def text(self) -> str:
        subject, sensor = self.key
        if self.action == "resumed":
            return f"fusion: resumed {subject} {sensor} from the {self.decision.reason}"
        verb = "initialised" if self.action == "initialised" else "re-initialised"
        return f"fusion: {verb} {subject} {sensor} at {self.rate_hz:g} Hz ({self.decision.reason})"

    @property
    def values(self) -> dict[str, float]:
        v = {"rate_hz": self.rate_hz}
        if self.had_checkpoint:
            v.update({"state_age_s": self.decision.age_s, "hub_gap_s": self.decision.gap_s})
        return v


class Resume:
    """Checkpoints and marks of one replica's sensors; see the module docstring.

    ``state_dir`` None: no checkpoints (every sensor initialised, nothing saved). ``counters`` gets
    samples_skipped_already_published, samples_fetched_from_cache, sensors_resumed, sensors_initialised and
    checkpoints_written; ``error(message)`` is told what could not be read or written.
    """

    def __init__(
        self,
        state_dir: Path | None,
        *,
        filter: str,
        filter_id: str,
        params: Ekf2Params,
        params_json: str,
        rate_hz: float | None,
        max_age_s: float,
        max_gap_s: float,
        counters: Counters,
        error: Callable[[str], None],
        writer: str = "",
    ) -> None:
        self.state_dir = state_dir
        self.filter, self.filter_id = filter, filter_id
        self.params, self.params_json = params, params_json
        self.rate_hz = rate_hz
        self.max_age_s, self.max_gap_s = max_age_s, max_gap_s
        self.counters = counters
        self.error = error
        self.writer = writer
        self._checkpoints: dict[SensorKey, ckpt.Checkpoint | None] = {}
        self._marks: dict[SensorKey, ckpt.Mark | None] = {}  # what earlier runs published, per sensor
        self._saved_t: dict[SensorKey, int] = {}
        self._rx_last: dict[SensorKey, int] = {}
        self._pool: ThreadPoolExecutor | None = None  # the background checkpoint writer, made at first use
        self._saving: Future | None = None

    @classmethod
    def for_config(
        cls, cfg: FusionConfig, counters: Counters, error: Callable[[str], None], *, writer: str = "",
        checkpoints: bool = True,
    ) -> Resume:  # fmt: skip
        """The Resume of a replica run with ``cfg`` (its state directory unless ``checkpoints`` is False)."""
        return cls(
            cfg.state_dir if checkpoints else None,
            filter=cfg.filter,
            filter_id=cfg.filter_id,
            params=cfg.params,
            params_json=json.dumps(cfg.params.to_dict(), sort_keys=True),
            rate_hz=cfg.rate_hz,
            max_age_s=cfg.resume_max_age_s,
            max_gap_s=cfg.resume_max_gap_s,
            counters=counters,
            error=error,
            writer=writer,
        )

    # --- meeting a sensor

    def checkpoint(self, k: SensorKey) -> ckpt.Checkpoint | None:
        """The sensor's saved state (read once), None when there is none or it is unreadable (said once)."""
        if k in self._checkpoints:
            return self._checkpoints[k]
        ck = None
        if self.state_dir is not None:
            try:
                ck = ckpt.load(self.state_dir, *k)
            except ckpt.CheckpointError as e:
                self.error(f"fusion: {e}; {k[0]} {k[1]} starts afresh")
        self._checkpoints[k] = ck
        return ck

    def unpublished(self, k: SensorKey, msgs: list[Pending]) -> list[Pending]:
        """``msgs`` without the samples an earlier run already published (at or before the sensor's mark)."""
        if k not in self._marks:
            ck = self.checkpoint(k)
            self._marks[k] = ck.mark if ck is not None else None
        mark = self._marks[k]
        if mark is None:
            return msgs
        out = []
        for m in msgs:
            old = mark.covers(m.batch.t_ns, m.batch.rx_ns)
            if old.any():
                self.counters.inc("samples_skipped_already_published", int(old.sum()))
                if old.all():
                    continue
                m = Pending(take_samples(m.batch, ~old), m.recv_ns)
            out.append(m)
        return out

    def none_published(self, ks: list[SensorKey], t_ns: np.ndarray, rx_ns: np.ndarray) -> bool:
        """Whether :meth:`unpublished` would keep every sample of the sensors ``ks`` whole: t_ns, rx_ns [S, T]
        int64, row s of sensor ``ks[s]``. False also when a sensor's mark is not known yet (its first tick)."""
        if any(k not in self._marks for k in ks):
            return False
        marks = [self._marks[k] for k in ks]
        if all(m is None for m in marks):
            return True
        has = np.array([m is not None for m in marks])
        mark_t = np.array([m.t_ns if m is not None else 0 for m in marks], dtype=np.int64)
        mark_rx = np.array([m.rx_ns if m is not None and m.rx_ns > 0 else _NEVER for m in marks], dtype=np.int64)
        old = (t_ns <= mark_t[:, None]) & (rx_ns <= mark_rx[:, None]) & has[:, None]  # Mark.covers, every row
        return not old.any()

    def start(self, k: SensorKey, msgs: list[Pending], fetch: FetchGap) -> Start | None:
        """Resume ``k`` from its checkpoint or initialise it (``msgs``: its first unpublished messages, in
        order); None while its rate is not known yet (one sample so far: wait for the next message)."""
        ck = self.checkpoint(k)
        if ck is not None:
            msgs = self._fill_gap(k, ck, msgs, fetch)
        first_t = int(msgs[0].batch.t_ns[0])
        d = ckpt.decide(
            ck,
            first_t,
            filter=self.filter,
            params_json=self.params_json,
            max_age_s=self.max_age_s,
            max_gap_s=self.max_gap_s,
        )
        if d.resume:
            state = ck.state
            rate = 1.0 / float(state.dt_nom[0])
        else:
            rate = self.rate_hz or (1.0 / float(ck.state.dt_nom[0]) if ck is not None else None)
            if rate is None:
                rate = estimate_rate_hz(np.concatenate([m.batch.t_ns for m in msgs]))
                if rate is None:
                    return None
            state = Ekf2State.initial(1, rate, self.params)
        action = "resumed" if d.resume else "initialised" if ck is None else "reinitialised"
        self.counters.inc("sensors_resumed" if d.resume else "sensors_initialised")
        return Start(k, state, msgs, rate, action, d, ck is not None)

    def _fill_gap(self, k: SensorKey, ck: ckpt.Checkpoint, msgs: list[Pending], fetch: FetchGap) -> list[Pending]:
        """``msgs`` preceded by the samples between the checkpoint and them, fetched from the raw cache."""
        first_t = int(msgs[0].batch.t_ns[0])
        dt_ns = float(ck.state.dt_nom[0]) * 1e9
        if first_t - ck.t_last_ns <= 1.5 * dt_ns:
            return msgs
        filled = after_mark(fetch(k, ck.mark, first_t), ck.mark, first_t)
        n = sum(len(b) for b in filled)
        left_ns = first_t - (int(filled[-1].t_ns[-1]) if filled else ck.t_last_ns)
        log.info(
            "fusion: %s %s: %d sample(s) since the saved state fetched from the raw cache%s",
            *k,
            n,
            f"; {left_ns * 1e-6:.0f} ms of samples before the next one are not there" if left_ns > 1.5 * dt_ns else "",
        )
        self.counters.inc("samples_fetched_from_cache", n)
        if not filled:
            return msgs
        last = filled[-1]
        rx = int(last.rx_ns.max()) if last.rx_ns is not None and len(last.rx_ns) else 0
        self._marks[k] = ckpt.Mark(int(last.t_ns[-1]), max(rx, ck.rx_last_ns))
        now = time.time_ns()
        return [Pending(b, now) for b in filled] + msgs

    # --- after publishing

    def published(self, k: SensorKey, rx_ns: np.ndarray | None) -> None:
        """Note the receive times of samples whose orientations were just published."""
        if rx_ns is not None and len(rx_ns):
            rx = int(rx_ns.max())
            if rx > self._rx_last.get(k, 0):
                self._rx_last[k] = rx

    def published_rows(self, ks: list[SensorKey], rx_last: np.ndarray) -> None:
        """:meth:`published` for the sensors ``ks``, each with the newest receive time of its samples
        (``rx_last`` [S] int64 ns)."""
        for k, rx in zip(ks, rx_last.tolist(), strict=True):
            if rx > self._rx_last.get(k, 0):
                self._rx_last[k] = rx

    def save_all(self, bank: SensorBank, *, background: bool = False) -> None:
        """Save the checkpoint of every sensor of ``bank`` whose state moved since its last save. Call only after
        publishing the orientations the states cover.

        The states are taken now; ``background=True`` writes the files on a writer thread (a save is ~0.5 ms
        CPU but ~3 ms wall per sensor, mostly the atomic rename, which stalled every sensor's tick once a
        period), skipping this period when the previous one is still being written. Otherwise (at the end)
        it waits for that writer and writes here."""
        if self.state_dir is None:
            return
        todo = [self._checkpoint_of(bank, k) for k in bank.keys if self._saved_t.get(k) != self._t_of(bank, k)]
        if not todo:
            return
        if not background:
            self.wait_saved()
            self._write(todo)
        elif self._saving is not None and not self._saving.done():
            self.counters.inc("checkpoints_deferred")
        else:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="fusion-checkpoints")
            self._saving = self._pool.submit(self._write, todo)

    def wait_saved(self) -> None:
        """Wait until checkpoints being written in the background are on disk."""
        if self._saving is not None:
            self._saving.result()
            self._saving = None

    def close(self) -> None:
        """Finish background writes and stop the writer thread."""
        self.wait_saved()
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    @staticmethod
    def _t_of(bank: SensorBank, k: SensorKey) -> int:
        return int(bank.t_prev[bank.index[k]])

    def _checkpoint_of(self, bank: SensorBank, k: SensorKey) -> ckpt.Checkpoint:
        return ckpt.Checkpoint(
            subject=k[0],
            sensor=k[1],
            state=bank.packed(k),
            t_last_ns=self._t_of(bank, k),
            rx_last_ns=self._rx_last.get(k, 0),
            wall_ns=time.time_ns(),
            filter=self.filter_id,
            params_json=self.params_json,
            writer=self.writer,
        )

    def _write(self, todo: list[ckpt.Checkpoint]) -> None:
        for ck in todo:
            try:
                ckpt.save(self.state_dir, ck)
            except OSError as e:
                self.error(
                    f"fusion: cannot save the state of {ck.subject} {ck.sensor} in {self.state_dir} ({e}); "
                    "resume will be lost"
                )
                continue
            self._saved_t[(ck.subject, ck.sensor)] = ck.t_last_ns
            self.counters.inc("checkpoints_written")
