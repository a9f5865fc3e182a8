"""The fusion adapter: raw samples of this replica's sensors → one batched filter step → orientations.

Subscribes the raw bundles ``mocap/<site>/<person>/imu/raw`` that ingest writes (one ImuBundle per
subject and tick) and the per-sensor ``mocap/<site>/<person>/imu/<sensor>/raw`` of earlier writers and
recordings (lossless: history from the ingest's cache, heartbeat recovery), keeps the sensors whose
``subject/sensor`` hashes to this replica's shard (``--shard i/n``), gathers a tick's messages of all
of them, runs them in one call of the EKF#2 loop (:class:`services.fusion.bank.SensorBank`) and
answers in the form it was asked: per raw batch one OrientationBatch with the same hub times, put
together per subject and tick as one OrientationBundle on ``.../imu/orientation`` for bundled sensors,
alone on ``.../imu/<sensor>/orientation`` for the others (lossless publishers). Every raw sample gets
exactly one orientation sample. States are checkpointed per sensor about once a
second and at SIGTERM; a restarted replica resumes a sensor from its checkpoint when it is recent
and re-initialises it otherwise, saying which on ``mocap/<subject>/events`` and in the log
(services/fusion/README.md). No algorithm lives here: the filter is imocap.core.fusion.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from dataclasses import replace

import numpy as np

from imocap.bus import keys
from imocap.bus.codec import (
    ImuColumns,
    ImuSamples,
    Orientations,
    decode_imu,
    decode_imu_bundle,
    decode_imu_columns,
    encode_orientation,
    encode_orientation_bundle,
    warm_up_scan,
)
from imocap.bus.config import BusConfig
from imocap.bus.lossless import declare_lossless_publisher, declare_lossless_subscriber
from imocap.bus.service import Service, StartupError, undeclare_all
from services.fusion import checkpoint as ckpt
from services.fusion.bank import Block, SensorBank, SensorKey, warm_up
from services.fusion.column_tick import BundlePart, ColumnTick
from services.fusion.config import FusionConfig
from services.fusion.resume import Pending, Resume, Start

log = logging.getLogger("imocap.fusion")

#: A sensor that sent nothing for this long is not waited for when a tick is gathered.
ACTIVE_S = 0.5
_UNROUTED = object()


def _block(batches: list[ImuSamples]) -> Block:
    """One filter block from a sensor's consecutive batches (a single batch's arrays as they are)."""
    if len(batches) == 1:
        b = batches[0]
        return Block(gyr=b.gyr, acc=b.acc, mag=b.mag, t_ns=b.t_ns)
    return Block(
        gyr=np.concatenate([b.gyr for b in batches]),
        acc=np.concatenate([b.acc for b in batches]),
        mag=np.concatenate([b.mag for b in batches]),
        t_ns=np.concatenate([b.t_ns for b in batches]),
    )


class Fusion:
    """One fusion replica. ``run()`` returns when stopped (SIGTERM/SIGINT) or ``seconds`` have passed."""

    def __init__(self, cfg: FusionConfig, bus: BusConfig, *, instance: str | None = None) -> None:
        self.cfg = cfg
        self.bus = bus
        self.instance = instance
        self.bank = SensorBank(cfg.params)
        self.calibration = self._load_calibration()
        self.svc: Service | None = None
        self._cond = threading.Condition()
        self._pending: dict[SensorKey | str, deque] = {}  # sensor → its Pending; bundled subject → its BundleParts
        # raw key → its sensor (per-sensor key), its subject (bundle key: the batches are routed one by one), or
        # None when not this replica's
        self._routes: dict[str, SensorKey | str | None] = {}
        self._owned: dict[SensorKey, bool] = {}  # bundled sensor → whether this replica owns it
        self._bundled: set[SensorKey] = set()  # sensors whose raw comes in bundles (answered in bundles)
        self._bundle_pubs: dict[str, object] = {}  # subject → its orientation bundle publisher
        self._gap_cache: dict[str, list[ImuSamples]] = {}  # subject → its raw bundle cache, fetched this tick
        self._first_pending: float | None = None
        self._last_arrival: dict[SensorKey, float] = {}
        self._n_active = 0  # sensors that sent within ACTIVE_S, as the gatherer last counted them
        self._deferred: dict[SensorKey, list[Pending]] = {}  # waiting for a second time stamp (rate)
        self._pubs: dict[SensorKey, object] = {}
        self.resume: Resume | None = None  # made when the service is on the bus (its counters, its name)
        self._hop_ns: deque[int] = deque(maxlen=20_000)
        self._sensor_samples: dict[SensorKey, int] = {}
        self._bad_logged = 0
        self._cal_warned: set[SensorKey] = set()
        self._column_tick: ColumnTick | None = None  # the tick in arrays, made with the first tick
        self._layouts: dict[tuple[str, tuple[str, ...]], tuple[list[int], list[SensorKey]]] = {}  # _owned_rows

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
            self.resume = Resume.for_config(cfg, svc.counters, svc.error, writer=svc.who)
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
                    self.resume.save_all(self.bank)
                    self.resume.close()
                    self._status_hook(svc)
                    log.info(
                        "fusion: stopped; %d sample(s) of %d sensor(s) fused",
                        svc.counters.get("samples_published"),
                        len(self.bank),
                    )
        return 0

    def _warm_up(self) -> None:
        """Load (or, in a fresh environment, compile) the filter and the bundle scan before the first samples
        wait for them."""
        log.debug("fusion: filter ready in %.2f s", warm_up(self.cfg.params))
        warm_up_scan()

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
                self.resume.save_all(self.bank, background=True)

    # --- receiving (subscriber thread)

    def _on_raw(self, sample) -> None:
        svc = self.svc
        key = str(sample.key_expr)
        k = self._routes.get(key, _UNROUTED)
        if k is _UNROUTED:
            k = self._routes[key] = self._route(key)
        if k is None:
            svc.counters.inc("messages_other_shards")
            return
        recv = time.time_ns()
        try:
            got = self._received(k, sample.payload.to_bytes(), recv)
        except Exception as e:  # noqa: BLE001 - a malformed message is counted and skipped
            svc.counters.inc("messages_bad")
            self._bad(f"fusion: undecodable message on {key} skipped ({type(e).__name__}: {e})")
            return
        if not got:
            return
        with self._cond:
            now = time.monotonic()
            for pk, p in got:
                q = self._pending.get(pk)
                if q is None:
                    q = self._pending[pk] = deque()
                q.append(p)
                self._last_arrival[pk] = now
            if self._first_pending is None:
                self._first_pending = now
            # wake the gatherer only when it has something to decide: the tick's first message, or one from
            # each recently active sensor or bundle (a wake-up per message cost a thread switch per message)
            if len(self._pending) == len(got) or len(self._pending) >= self._n_active:
                self._cond.notify()

    def _received(self, k: SensorKey | str, payload: bytes, recv: int) -> list[tuple[SensorKey | str, object]]:
        """A raw message as what waits for the tick, with the key it waits under: a per-sensor message under
        its sensor; a raw bundle whole under its subject (a BundlePart of the batches this replica owns), or,
        when it cannot be decoded joined, its batches under their sensors. Empty when nothing is for us."""
        c = self.svc.counters
        if not isinstance(k, str):
            b = decode_imu(payload, extras=False)
            if not len(b):
                c.inc("messages_empty")
            return [(k, Pending(b, recv))] if len(b) else []
        got = decode_imu_columns(payload, extras=False)
        if isinstance(got, ImuColumns):
            rows, ks = self._owned_rows(k, got)
            if rows:
                return [(k, BundlePart(got, rows, ks, recv))]
            c.inc("messages_empty" if not any(got.counts) else "messages_other_shards")
            return []
        mine = [(self._own(k, b.sensor), Pending(b, recv)) for b in got if len(b)]
        mine = [(sk, p) for sk, p in mine if sk is not None]
        for sk, _ in mine:
            self._bundled.add(sk)
        if not mine:
            c.inc("messages_empty" if not any(len(b) for b in got) else "messages_other_shards")
        return mine

    def _owned_rows(self, subject: str, bundle: ImuColumns) -> tuple[list[int], list[SensorKey]]:
        """The non-empty batches of ``bundle`` this replica owns, and their sensors (the layout kept per subject
        and sensor list: a live bundle repeats it every tick)."""
        layout = self._layouts.get((subject, bundle.sensors))
        if layout is None:
            owned = [(i, self._own(subject, s)) for i, s in enumerate(bundle.sensors)]
            layout = ([i for i, sk in owned if sk is not None], [sk for _, sk in owned if sk is not None])
            self._bundled.update(layout[1])
            if len(self._layouts) > 1000:
                self._layouts.clear()
            self._layouts[(subject, bundle.sensors)] = layout
        rows, ks = layout
        if all(bundle.counts[r] for r in rows):
            return rows, ks
        keep = [j for j, r in enumerate(rows) if bundle.counts[r]]
        return [rows[j] for j in keep], [ks[j] for j in keep]

    def _route(self, key: str) -> SensorKey | str | None:
        """The sensor a per-sensor raw key belongs to when this replica owns it, the subject of a raw bundle
        key (its batches are routed one by one, by the key's subject: the key is authoritative, as for
        per-sensor keys), else None (kept per key: parsing and hashing every message's key cost more than
        its decode)."""
        p = keys.parse(key)
        if p is not None and p.kind == "raw_bundle":
            return p.subject
        if p is None or p.kind != "raw" or not self.cfg.owns(p.subject, p.sensor):
            return None
        return (p.subject, p.sensor)

    def _own(self, subject: str, sensor: str) -> SensorKey | None:
        """A bundled batch's sensor when this replica owns it (kept per sensor, as _route). Its name comes from
        the payload, not from a key: one that is not a valid key chunk is refused (it would name files)."""
        sk = (subject, sensor)
        owned = self._owned.get(sk)
        if owned is None:
            try:
                keys.validate_name("sensor", sensor)
                owned = self.cfg.owns(*sk)
            except keys.BadKey as e:
                self._bad(f"fusion: a raw bundle of {subject} has a batch of a bad sensor name, skipped ({e})")
                owned = False
            self._owned[sk] = owned
        return sk if owned else None

    def _on_miss(self, miss) -> None:
        self.svc.counters.inc("raw_messages_missed", miss.nb)
        self.svc.error(f"fusion: {miss.nb} raw message(s) could not be recovered (source {miss.source})")

    def _bad(self, message: str) -> None:
        self._bad_logged += 1
        if self._bad_logged <= 3 or self._bad_logged % 1000 == 0:
            self.svc.error(message + (f" [{self._bad_logged} so far]" if self._bad_logged > 3 else ""))

    # --- gathering a tick (main thread)

    def _gather(self, timeout: float) -> dict[SensorKey | str, list]:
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
                self._n_active = len(active)
                if all(self._pending.get(k) for k in active) or now >= wait_until or self.svc.stopping:
                    break
                self._cond.wait(wait_until - now)
            return self._take_pending()

    def _drain(self) -> dict[SensorKey | str, list]:
        with self._cond:
            return self._take_pending()

    def _take_pending(self) -> dict[SensorKey | str, list]:
        out = {k: list(q) for k, q in self._pending.items() if q}
        self._pending = {}
        self._first_pending = None
        return out

    # --- processing

    def _process(self, batch: dict) -> None:
        """One tick: ``batch`` maps each sensor to its messages and each bundled subject to its BundleParts."""
        c = self.svc.counters
        c.inc("messages_in", sum(len(m.rows) if isinstance(m, BundlePart) else 1 for q in batch.values() for m in q))
        c.inc("samples_in", sum(len(m) for msgs in batch.values() for m in msgs))
        if self._in_arrays(batch):
            return
        batch = self._per_sensor(batch)
        work: dict[SensorKey, deque[Pending]] = {}
        self._gap_cache.clear()
        for k, msgs in batch.items():
            msgs = self.resume.unpublished(k, self._deferred.pop(k, []) + msgs)
            if not msgs:
                continue
            if k not in self.bank:
                ready = self._start_sensor(k, msgs)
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
                blocks[k] = _block([m.batch for m in take])
            outs = self.bank.step(blocks)
            c.inc("filter_calls")
            bundles: dict[str, list[Orientations]] = {}
            published = [self._publish(k, take, outs[k], bundles) for k, take in parts.items()]
            for subject, group in bundles.items():
                self._bundle_pubs[subject].put(encode_orientation_bundle(subject, group))
            c.inc("messages_published", len(bundles) + sum(len(t) for k, t in parts.items() if k in self._pubs))
            c.inc("samples_published", sum(published))

    def _in_arrays(self, batch: dict) -> bool:
        """Run the tick in arrays when it has the live shape (services/fusion/column_tick.py); False: not done."""
        if not batch or self._deferred or not all(isinstance(k, str) and len(q) == 1 for k, q in batch.items()):
            return False
        parts = [q[0] for q in batch.values()]
        if any(k in self._pubs for p in parts for k in p.keys):
            return False
        tick = self._column_tick
        if tick is None:
            tick = self._column_tick = ColumnTick(self.bank, self.resume, self.cfg.filter_id, set(self.calibration))
        answers = tick.run(parts) if tick.fits(parts) else None
        if answers is None:
            return False
        for a in answers:
            self._bundle_pubs[a.subject].put(a.payload)
        now, n = time.time_ns(), parts[0].bundle.counts[parts[0].rows[0]]
        for p in parts:
            self._hop_ns.append(now - p.recv_ns)
            for k in p.keys:
                self._sensor_samples[k] = self._sensor_samples.get(k, 0) + n
        c = self.svc.counters
        c.inc("filter_calls")
        c.inc("ticks_in_arrays")
        c.inc("messages_published", len(answers))
        c.inc("samples_published", sum(a.samples for a in answers))
        return True

    @staticmethod
    def _per_sensor(batch: dict) -> dict[SensorKey, list[Pending]]:
        """``batch`` with each BundlePart taken apart into its sensors' messages, in order of arrival."""
        out: dict[SensorKey, list[Pending]] = {}
        for k, msgs in batch.items():
            if not isinstance(k, str):
                out.setdefault(k, []).extend(msgs)
                continue
            for part in msgs:
                for sk, p in part.pending():
                    out.setdefault(sk, []).append(p)
        return out

    def _start_sensor(self, k: SensorKey, msgs: list[Pending]) -> list[Pending] | None:
        """Add ``k`` to the bank, resumed or initialised (services/fusion/resume.py), with its publisher, and say
        which; returns the messages to fuse (a gap since its checkpoint first), None while its rate is unknown."""
        st = self.resume.start(k, msgs, self._fetch_gap)
        if st is None:
            return None
        self.bank.add(k, st.state)
        if k not in self._bundled:
            self._pubs[k] = self._lossless_publisher(keys.imu_orientation(*k))
        elif k[0] not in self._bundle_pubs:
            self._bundle_pubs[k[0]] = self._lossless_publisher(keys.imu_orientation_bundle(k[0]))
        self._announce(st)
        return st.msgs

    def _lossless_publisher(self, key: str):
        return declare_lossless_publisher(self.svc.session, key, cache_samples=self.cfg.cache_messages)

    def _announce(self, st: Start) -> None:
        self.svc.publish_event(
            st.key[0],
            st.event_kind,
            st.text,
            sensor=st.key[1],
            t_ns=int(st.msgs[0].batch.t_ns[0]),
            values=st.values,
            labels={"fusion": st.action, "reason": st.decision.reason, "shard": self.cfg.shard_text},
        )

    def _fetch_gap(self, k: SensorKey, mark: ckpt.Mark, before_t: int) -> list[ImuSamples]:
        """Every raw message of ``k`` the ingest's recovery cache holds (resume.after_mark keeps the gap's).

        A restarted replica normally gets them as the subscriber's history; measured here, that history
        is sometimes lost when the replica starts within a second or two of its predecessor's exit
        (zenoh 1.10.2: the live samples are delivered first, the late history replies are then dropped
        as old). So the gap is asked for explicitly: the advanced publisher's cache answers queries on
        ``<key>/@adv/**`` with every message it holds. A bundled subject's cache is asked once a tick for
        all its sensors that start in it.
        """
        if k not in self._bundled:
            return self._query_cache(keys.imu_raw(*k), decode_imu, f"{k[0]} {k[1]}")
        got = self._gap_cache.get(k[0])
        if got is None:
            got = self._gap_cache[k[0]] = [
                b for bundle in self._query_cache(keys.imu_raw_bundle(k[0]), decode_imu_bundle, k[0]) for b in bundle
            ]
        return [b for b in got if b.sensor == k[1]]

    def _query_cache(self, key: str, decode, what: str) -> list:
        """The decoded messages the advanced publisher of ``key`` holds (bad ones skipped), oldest first."""
        import zenoh

        got = []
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
                    got.append(decode(r.ok.payload.to_bytes()))
                except Exception:  # noqa: BLE001 - a bad cached message is skipped like a live one
                    continue
        except Exception as e:  # noqa: BLE001 - the fill is best effort; the filter handles a gap
            self.svc.error(f"fusion: could not query the raw cache of {what} ({e})")
        return got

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

    def _publish(self, k: SensorKey, take: list[Pending], out, bundles: dict[str, list[Orientations]]) -> int:
        """Publish the orientations of ``take``'s samples (``out``: the filter's outputs for them, in order), or
        for a bundled sensor add them to its subject's ``bundles``; returns how many samples."""
        pub = self._pubs.get(k)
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
            if pub is None:
                bundles.setdefault(k[0], []).append(o)
            else:
                pub.put(encode_orientation(o))
            i += n
            self._hop_ns.append(time.time_ns() - m.recv_ns)
            self.resume.published(k, b.rx_ns)
        self._sensor_samples[k] = self._sensor_samples.get(k, 0) + i
        return i

    # --- health

    def _status_hook(self, svc: Service) -> None:
        svc.counters.update({f"sensor.{s}/{n}.samples": v for (s, n), v in self._sensor_samples.items()})
        svc.info["sensors"] = ",".join(f"{s}/{n}" for s, n in self.bank.keys)
        with self._cond:
            queued = sum(len(m) for q in self._pending.values() for m in q)
        svc.rates["queued_samples"] = float(queued)
        hop = np.array(self._hop_ns, dtype=np.int64)
        if hop.size:
            svc.rates["hop_latency_ms_p50"] = float(np.percentile(hop, 50) * 1e-6)
            svc.rates["hop_latency_ms_p99"] = float(np.percentile(hop, 99) * 1e-6)
