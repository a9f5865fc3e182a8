"""The fusion adapter: raw samples of this replica's sensors → one batched filter step → orientations.

Subscribes ``mocap/<site>/<person>/imu/<sensor>/raw`` (lossless: history from the ingest's cache,
heartbeat recovery), keeps the sensors whose ``subject/sensor`` hashes to this replica's shard
(``--shard i/n``), gathers a tick's messages of all of them, runs them in one call of the EKF#2
loop (:class:`services.fusion.bank.SensorBank`) and publishes, per raw message, one
OrientationBatch with the same hub times on ``.../orientation`` (lossless publisher). Every raw
sample gets exactly one orientation sample. States are checkpointed per sensor about once a
second and at SIGTERM; a restarted replica resumes a sensor from its checkpoint when it is recent
and re-initialises it otherwise, saying which on ``mocap/<subject>/events`` and in the log
(services/fusion/README.md). No algorithm lives here: the filter is imocap.core.fusion.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from imocap.bus import keys
from imocap.bus.codec import Event, ImuSamples, Orientations, decode_imu, encode_orientation
from imocap.bus.config import BusConfig
from imocap.bus.lossless import declare_lossless_publisher, declare_lossless_subscriber
from imocap.bus.service import Service, StartupError, undeclare_all
from imocap.core.fusion.state import Ekf2State
from services.fusion import checkpoint as ckpt
from services.fusion.bank import Block, SensorBank, SensorKey, warm_up
from services.fusion.config import FusionConfig

log = logging.getLogger("imocap.fusion")

#: A sensor that sent nothing for this long is not waited for when a tick is gathered.
ACTIVE_S = 0.5


@dataclass
class Pending:
    """One received raw message, waiting for its tick."""

    batch: ImuSamples
    recv_ns: int  # wall clock when the subscriber got it (hop latency)


def estimate_rate_hz(t_ns: np.ndarray) -> float | None:
    """Nominal rate from a stream's first time stamps: 1 / median positive step; None if there is none."""
    d = np.diff(np.asarray(t_ns, dtype=np.int64))
    d = d[d > 0]
    return float(1e9 / np.median(d)) if d.size else None


def _take(b: ImuSamples, keep: np.ndarray) -> ImuSamples:
    """The samples of ``b`` where ``keep`` is true."""

    arrays = ("t_ns", "acc", "gyr", "mag", "temp", "status", "rx_ns", "seq")
    return replace(b, **{a: getattr(b, a)[keep] for a in arrays if getattr(b, a) is not None})


class Fusion:
    """One fusion replica. ``run()`` returns when stopped (SIGTERM/SIGINT) or ``seconds`` have passed."""

    def __init__(self, cfg: FusionConfig, bus: BusConfig, *, instance: str | None = None) -> None:
        self.cfg = cfg
        self.bus = bus
        self.instance = instance
        self.bank = SensorBank(cfg.params)
        self.params_json = json.dumps(cfg.params.to_dict(), sort_keys=True)
        self.calibration = self._load_calibration()
        self.svc: Service | None = None
        self._cond = threading.Condition()
        self._pending: dict[SensorKey, deque[Pending]] = {}
        self._first_pending: float | None = None
        self._last_arrival: dict[SensorKey, float] = {}
        self._deferred: dict[SensorKey, list[Pending]] = {}  # waiting for a second time stamp (rate)
        self._pubs: dict[SensorKey, object] = {}
        self._checkpoints: dict[SensorKey, ckpt.Checkpoint | None] = {}
        self._marks: dict[SensorKey, ckpt.Mark | None] = {}  # what earlier runs published, per sensor
        self._saved_t: dict[SensorKey, int] = {}
        self._rx_last: dict[SensorKey, int] = {}
        self._hop_ns: deque[int] = deque(maxlen=20_000)
        self._sensor_samples: dict[SensorKey, int] = {}
        self._bad_logged = 0
        self._cal_warned: set[SensorKey] = set()

    def _load_calibration(self):
        if not self.cfg.calibration:
            return {}
        from imocap.core.calibration.triad import CalibrationError, load_calibration

        try:
            return load_calibration(self.cfg.calibration)
        except CalibrationError as e:
            raise StartupError(f"fusion: {e}") from None

    # --- lifecycle

    def run(self, seconds: float | None = None) -> int:
        cfg = self.cfg
        if cfg.state_dir is not None:
            try:
                cfg.state_dir.mkdir(parents=True, exist_ok=True)
                probe = cfg.state_dir / f".probe-{id(self)}"
                probe.write_bytes(b"")
                probe.unlink()
            except OSError as e:
                raise StartupError(
                    f"fusion: cannot write checkpoints to {cfg.state_dir} ({e.strerror}); give a writable "
                    "--state-dir (or IMOCAP_FUSION_STATE_DIR), or --state-dir none to run without resume"
                ) from None
        self._warm_up()
        with Service("fusion", bus=self.bus, instance=self.instance) as svc:
            self.svc = svc
            svc.info.update(
                {
                    "shard": cfg.shard_text,
                    "subjects": ",".join(cfg.subjects),
                    "filter": cfg.filter_id,
                    "state_dir": str(cfg.state_dir) if cfg.state_dir else "none",
                }
            )
            if cfg.source_file:
                svc.info["config"] = cfg.source_file
            svc.status_hooks.append(self._status_hook)
            subs = [
                declare_lossless_subscriber(svc.session, ke, self._on_raw, on_miss=self._on_miss)
                for ke in cfg.subscriptions()
            ]
            log.info(
                "fusion: shard %s, %s, subscribed %s; checkpoints %s",
                cfg.shard_text,
                cfg.filter_id,
                ", ".join(cfg.subscriptions()),
                f"in {cfg.state_dir}" if cfg.state_dir else "off",
            )
            deadline = None if seconds is None else time.monotonic() + seconds
            try:
                self._loop(deadline)
            finally:
                undeclare_all(subs)
                try:
                    self._process(self._drain())
                finally:
                    self._checkpoint_all()
                    self._status_hook(svc)
                    log.info(
                        "fusion: stopped; %d sample(s) of %d sensor(s) fused",
                        svc.counters.get("samples_published"),
                        len(self.bank),
                    )
        return 0

    def _warm_up(self) -> None:
        """Load (or, in a fresh environment, compile) the filter before the first samples wait for it."""
        log.debug("fusion: filter ready in %.2f s", warm_up(self.cfg.params))

    def _loop(self, deadline: float | None) -> None:
        svc = self.svc
        next_ck = time.monotonic() + self.cfg.checkpoint_period_s
        while not svc.stopping and (deadline is None or time.monotonic() < deadline):
            batch = self._gather(0.1)
            if batch:
                try:
                    self._process(batch)
                except Exception as e:  # noqa: BLE001 - one bad tick must not stop the service
                    svc.error(f"fusion: a filter tick failed ({type(e).__name__}: {e}); going on")
                    log.debug("tick failure", exc_info=True)
            if time.monotonic() >= next_ck:
                next_ck = time.monotonic() + self.cfg.checkpoint_period_s
                self._checkpoint_all()

    # --- receiving (subscriber thread)

    def _on_raw(self, sample) -> None:
        svc = self.svc
        key = str(sample.key_expr)
        p = keys.parse(key)
        if p is None or p.kind != "raw":
            return
        if not self.cfg.owns(p.subject, p.sensor):
            svc.counters.inc("messages_other_shards")
            return
        recv = time.time_ns()
        try:
            b = decode_imu(sample.payload.to_bytes())
        except Exception as e:  # noqa: BLE001 - a malformed message is counted and skipped
            svc.counters.inc("messages_bad")
            self._bad(f"fusion: undecodable message on {key} skipped ({type(e).__name__}: {e})")
            return
        if len(b) == 0:
            svc.counters.inc("messages_empty")
            return
        k = (p.subject, p.sensor)
        with self._cond:
            self._pending.setdefault(k, deque()).append(Pending(b, recv))
            now = time.monotonic()
            self._last_arrival[k] = now
            if self._first_pending is None:
                self._first_pending = now
            self._cond.notify()

    def _on_miss(self, miss) -> None:
        self.svc.counters.inc("raw_messages_missed", miss.nb)
        self.svc.error(f"fusion: {miss.nb} raw message(s) could not be recovered (source {miss.source})")

    def _bad(self, message: str) -> None:
        self._bad_logged += 1
        if self._bad_logged <= 3 or self._bad_logged % 1000 == 0:
            self.svc.error(message + (f" [{self._bad_logged} so far]" if self._bad_logged > 3 else ""))

    # --- gathering a tick (main thread)

    def _gather(self, timeout: float) -> dict[SensorKey, list[Pending]]:
        """The pending messages of a tick: once one arrived, wait up to ``batch_wait_ms`` for every
        recently active sensor to have one too (so that one filter call serves all of them)."""
        with self._cond:
            if not self._pending:
                self._cond.wait(timeout)
                if not self._pending:
                    return {}
            wait_until = (self._first_pending or time.monotonic()) + self.cfg.batch_wait_ms * 1e-3
            while True:
                now = time.monotonic()
                active = [k for k, t in self._last_arrival.items() if now - t < ACTIVE_S]
                if all(self._pending.get(k) for k in active) or now >= wait_until or self.svc.stopping:
                    break
                self._cond.wait(wait_until - now)
            return self._take_pending()

    def _drain(self) -> dict[SensorKey, list[Pending]]:
        with self._cond:
            return self._take_pending()

    def _take_pending(self) -> dict[SensorKey, list[Pending]]:
        out = {k: list(q) for k, q in self._pending.items() if q}
        self._pending = {}
        self._first_pending = None
        return out

    # --- processing

    def _process(self, batch: dict[SensorKey, list[Pending]]) -> None:
        c = self.svc.counters
        work: dict[SensorKey, deque[Pending]] = {}
        for k, msgs in batch.items():
            c.inc("messages_in", len(msgs))
            c.inc("samples_in", sum(len(m.batch) for m in msgs))
            msgs = self._skip_published(k, self._deferred.pop(k, []) + msgs)
            if not msgs:
                continue
            if k not in self.bank:
                ready = self._init_sensor(k, msgs)
                if ready is None:
                    self._deferred[k] = msgs
                    continue
                msgs = ready
            work[k] = deque(self._calibrated(k, m) for m in msgs)
        limit = self.cfg.max_block_samples
        while work:
            blocks: dict[SensorKey, Block] = {}
            parts: dict[SensorKey, list[Pending]] = {}
            for k, q in list(work.items()):
                take, n = [], 0
                while q and (not take or n + len(q[0].batch) <= limit):
                    m = q.popleft()
                    take.append(m)
                    n += len(m.batch)
                if not q:
                    del work[k]
                parts[k] = take
                bs = [m.batch for m in take]
                blocks[k] = Block(
                    gyr=np.concatenate([b.gyr for b in bs]),
                    acc=np.concatenate([b.acc for b in bs]),
                    mag=np.concatenate([b.mag for b in bs]),
                    t_ns=np.concatenate([b.t_ns for b in bs]),
                )
            outs = self.bank.step(blocks)
            c.inc("filter_calls")
            for k, take in parts.items():
                self._publish(k, take, outs[k])

    def _skip_published(self, k: SensorKey, msgs: list[Pending]) -> list[Pending]:
        """Drop samples whose orientation a previous run already published (raw history replayed after a
        restart, or delivered twice): those at or before the sensor's mark (checkpoint.Mark)."""
        if k not in self._marks:
            ck = self._checkpoint_for(k)
            self._marks[k] = ck.mark if ck is not None else None
        mark = self._marks[k]
        if mark is None:
            return msgs
        out = []
        for m in msgs:
            old = mark.covers(m.batch.t_ns, m.batch.rx_ns)
            if old.any():
                self.svc.counters.inc("samples_skipped_already_published", int(old.sum()))
                if old.all():
                    continue
                m = Pending(_take(m.batch, ~old), m.recv_ns)
            out.append(m)
        return out

    def _checkpoint_for(self, k: SensorKey) -> ckpt.Checkpoint | None:
        if k in self._checkpoints:
            return self._checkpoints[k]
        ck = None
        if self.cfg.state_dir is not None:
            try:
                ck = ckpt.load(self.cfg.state_dir, *k)
            except ckpt.CheckpointError as e:
                self.svc.error(f"fusion: {e}; {k[0]} {k[1]} starts afresh")
        self._checkpoints[k] = ck
        return ck

    def _fetch_gap(self, k: SensorKey, mark: ckpt.Mark, before_t: int) -> list[Pending]:
        """Raw samples after ``mark`` and before ``before_t`` from the ingest's recovery cache, in time order.

        A restarted replica normally gets them as the subscriber's history; measured here, that history
        is sometimes lost when the replica starts within a second or two of its predecessor's exit
        (zenoh 1.10.2: the live samples are delivered first, the late history replies are then dropped
        as old). So the gap is asked for explicitly: the advanced publisher's cache answers queries on
        ``<key>/@adv/**`` with every message it holds.
        """
        import zenoh

        key = keys.imu_raw(*k)
        got: list[ImuSamples] = []
        try:
            replies = self.svc.session.get(
                f"{key}/@adv/**",
                consolidation=zenoh.ConsolidationMode.NONE,
                accept_replies=zenoh.ReplyKeyExpr.ANY,
                timeout=2.0,
            )
            for r in replies:
                if r.ok is None:
                    continue
                try:
                    b = decode_imu(r.ok.payload.to_bytes())
                except Exception:  # noqa: BLE001 - a bad cached message is skipped like a live one
                    continue
                keep = ~mark.covers(b.t_ns, b.rx_ns) & (b.t_ns < before_t)
                if keep.any():
                    got.append(b if keep.all() else _take(b, keep))
        except Exception as e:  # noqa: BLE001 - the fill is best effort; the filter handles a gap
            self.svc.error(f"fusion: could not query the raw cache of {k[0]} {k[1]} ({e})")
        got.sort(key=lambda b: int(b.t_ns[0]))
        out, last = [], mark.t_ns
        now = time.time_ns()
        for b in got:  # strictly increasing hub time across messages (two caches may overlap)
            keep = b.t_ns > last
            if keep.any():
                b = b if keep.all() else _take(b, keep)
                out.append(Pending(b, now))
                last = int(b.t_ns[-1])
        return out

    def _init_sensor(self, k: SensorKey, msgs: list[Pending]) -> list[Pending] | None:
        """Resume ``k`` from its checkpoint or initialise it; returns the messages to fuse (a gap since the
        checkpoint filled from the raw cache first), or None while its rate is not known yet."""
        subject, sensor = k
        ck = self._checkpoint_for(k)
        if ck is not None:
            first_t = int(msgs[0].batch.t_ns[0])
            dt_ns = float(ck.state.dt_nom[0]) * 1e9
            if first_t - ck.t_last_ns > 1.5 * dt_ns:
                filled = self._fetch_gap(k, ck.mark, first_t)
                n = sum(len(m.batch) for m in filled)
                left = (first_t - (int(filled[-1].batch.t_ns[-1]) if filled else ck.t_last_ns)) * 1e-9
                log.info(
                    "fusion: %s %s: %d sample(s) since the saved state fetched from the raw cache%s",
                    subject,
                    sensor,
                    n,
                    f"; {left * 1e3:.0f} ms of samples before the next one are not there"
                    if left * 1e9 > 1.5 * dt_ns
                    else "",
                )
                self.svc.counters.inc("samples_fetched_from_cache", n)
                if filled:
                    msgs = filled + msgs
                    last = filled[-1].batch
                    rx = int(last.rx_ns.max()) if last.rx_ns is not None and len(last.rx_ns) else 0
                    self._marks[k] = ckpt.Mark(int(last.t_ns[-1]), max(rx, ck.rx_last_ns))
        first_t = int(msgs[0].batch.t_ns[0])
        d = ckpt.decide(
            ck,
            first_t,
            filter=self.cfg.filter,
            params_json=self.params_json,
            max_age_s=self.cfg.resume_max_age_s,
            max_gap_s=self.cfg.resume_max_gap_s,
        )
        if d.resume:
            state = ck.state
            rate = 1.0 / float(state.dt_nom[0])
        else:
            rate = self.cfg.rate_hz or (1.0 / float(ck.state.dt_nom[0]) if ck is not None else None)
            if rate is None:
                rate = estimate_rate_hz(np.concatenate([m.batch.t_ns for m in msgs]))
                if rate is None:
                    return None  # one sample so far: wait for the next message
            state = Ekf2State.initial(1, rate, self.cfg.params)
        self.bank.add(k, state)
        self._pubs[k] = declare_lossless_publisher(
            self.svc.session, keys.imu_orientation(subject, sensor), cache_samples=self.cfg.cache_messages
        )
        c = self.svc.counters
        if d.resume:
            c.inc("sensors_resumed")
            action, text = "resumed", f"fusion: resumed {subject} {sensor} from the {d.reason}"
        else:
            c.inc("sensors_initialised")
            action = "initialised" if ck is None else "reinitialised"
            verb = "initialised" if ck is None else "re-initialised"
            text = f"fusion: {verb} {subject} {sensor} at {rate:g} Hz ({d.reason})"
        values = {"rate_hz": rate}
        if ck is not None:
            values.update({"state_age_s": d.age_s, "hub_gap_s": d.gap_s})
        kind = {"resumed": Event.FILTER_RESUMED, "initialised": Event.FILTER_INITIALISED}.get(
            action, Event.FILTER_REINITIALISED
        )
        self.svc.publish_event(
            subject,
            kind,
            text,
            sensor=sensor,
            t_ns=first_t,
            values=values,
            labels={"fusion": action, "reason": d.reason, "shard": self.cfg.shard_text},
        )
        return msgs

    def _calibrated(self, k: SensorKey, m: Pending) -> Pending:
        cal = self.calibration.get(k[1])
        if cal is None:
            return m
        b = m.batch
        if b.calibrated:
            if k not in self._cal_warned:
                self._cal_warned.add(k)
                log.warning(
                    "fusion: %s %s arrives calibrated by ingest; its entry in %s is not applied again",
                    *k,
                    self.cfg.calibration,
                )
            return m
        acc, gyr, mag = cal.apply(b.acc, b.gyr, b.mag)
        return Pending(replace(b, acc=acc, gyr=gyr, mag=mag, calibrated=True), m.recv_ns)

    def _publish(self, k: SensorKey, take: list[Pending], out) -> None:
        c = self.svc.counters
        pub = self._pubs[k]
        i = 0
        for m in take:
            b = m.batch
            n = len(b)
            o = Orientations(
                subject=k[0],
                sensor=k[1],
                t_ns=b.t_ns,
                q_world_from_sensor=out.q_world_from_sensor[i : i + n],
                cov=out.cov[i : i + n],
                gyr_bias=out.gyro_bias[i : i + n],
                flags=out.flags[i : i + n].astype(np.uint32),
                rx_ns=b.rx_ns,
                filter=self.cfg.filter_id,
            )
            pub.put(encode_orientation(o))
            i += n
            self._hop_ns.append(time.time_ns() - m.recv_ns)
            if b.rx_ns is not None and len(b.rx_ns):
                self._rx_last[k] = max(self._rx_last.get(k, 0), int(b.rx_ns.max()))
        c.inc("messages_published", len(take))
        c.inc("samples_published", i)
        self._sensor_samples[k] = self._sensor_samples.get(k, 0) + i

    # --- checkpoints and health

    def _checkpoint_all(self) -> None:
        sd = self.cfg.state_dir
        if sd is None or self.svc is None:
            return
        for k in self.bank.keys:
            t = int(self.bank.t_prev[self.bank.index[k]])
            if self._saved_t.get(k) == t:
                continue
            try:
                ckpt.save(
                    sd,
                    ckpt.Checkpoint(
                        subject=k[0],
                        sensor=k[1],
                        state=self.bank.state(k),
                        t_last_ns=t,
                        rx_last_ns=self._rx_last.get(k, 0),
                        wall_ns=time.time_ns(),
                        filter=self.cfg.filter_id,
                        params_json=self.params_json,
                        writer=self.svc.who,
                    ),
                )
            except OSError as e:
                self.svc.error(f"fusion: cannot save the state of {k[0]} {k[1]} in {sd} ({e}); resume will be lost")
                continue
            self._saved_t[k] = t
            self.svc.counters.inc("checkpoints_written")

    def _status_hook(self, svc: Service) -> None:
        svc.counters.update({f"sensor.{s}/{n}.samples": v for (s, n), v in self._sensor_samples.items()})
        svc.info["sensors"] = ",".join(f"{s}/{n}" for s, n in self.bank.keys)
        with self._cond:
            queued = sum(len(m.batch) for q in self._pending.values() for m in q)
        svc.rates["queued_samples"] = float(queued)
        hop = np.array(self._hop_ns, dtype=np.int64)
        if hop.size:
            svc.rates["hop_latency_ms_p50"] = float(np.percentile(hop, 50) * 1e-6)
            svc.rates["hop_latency_ms_p99"] = float(np.percentile(hop, 99) * 1e-6)
