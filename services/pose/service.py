"""The pose adapter: segment frames of this replica's subjects → one batched BiRAE call → PoseFrames.

Subscribes ``mocap/<site>/<person>/segments`` (SegmentFrames; lossless subscriber, so history and
recovery work with a lossless publisher and plain puts are received too), keeps the subjects whose
id hashes to this replica's shard (``--shard i/n``), pushes every frame into the online scheduler
(:class:`imocap.core.pose.online.OnlineScheduler`: sliding window of ``past``/``future`` frames,
``hop`` frames per call, every due subject in one onnxruntime call of subjects × M rows) and
publishes one PoseFrame per input frame on ``mocap/<site>/<person>/pose`` (lossless publisher) once
the frame is final. No algorithm lives here: windows, MC dropout and flags are imocap.core.pose.

Magnetometer-robust mode: while a subject's segments carry ``mag_disturbed`` (fusion rejected a field,
passed on by anatomy) the subject runs on the magnetometer-free ``mag_model`` (3-parameter + rate), with
hysteresis (:mod:`imocap.core.pose.mode`) and no gap at the switch
(:class:`imocap.core.pose.switching.ModeSwitchingScheduler`); its PoseFrames say ``mode="mag_free"`` and that
model's id, and each switch is an Event MODE_SWITCHED.

Robustness: an undecodable or malformed message (wrong shapes, sensors missing) is counted
(``messages_bad``), logged (the first three, then every 1000th) and skipped; frames whose hub time
does not increase are dropped (``frames_out_of_order``); a subject appears with its first message
and, after ``idle_s`` without frames, is flushed (its last frames published with WARMING_UP, their
future window cut short) and forgotten. latency_ns is the time from the host's receive of the newest raw
sample a frame's prediction used (SegmentFrames.rx_ns, set by anatomy) to the frame's publication: the whole
pipeline's latency, including the model's future window (``future`` / rate: 0.5 s at 60 Hz by default);
segments without rx_ns (older producers) count from their own arrival here.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from imocap.bus import keys
from imocap.bus.codec import Event, Pose, Segments, decode_segments, encode_pose
from imocap.bus.config import BusConfig
from imocap.bus.lossless import declare_lossless_publisher, declare_lossless_subscriber
from imocap.bus.service import Service, StartupError, undeclare_all
from imocap.core.limits.flag import implausible_joints, limit_flags, shipped_maps
from imocap.core.pose.features import FeatureError
from imocap.core.pose.mode import FULL, MAG_FREE
from imocap.core.pose.online import OnlineScheduler, PoseFlag, PoseFrames, sensor_names
from imocap.core.pose.switching import ModeSwitchingScheduler
from imocap.runtime.pose_model import ModelError, PoseModel, engine
from services.pose.config import PoseConfig

log = logging.getLogger("imocap.pose")

#: Messages kept per pose publisher for recovery (60 Hz frames, one a message: 10 s, about 1 MB a subject).
POSE_CACHE = 600


@dataclass
class Pending:
    subject: str
    seg: Segments
    recv_ns: int


class PoseService:
    """One pose replica. ``run()`` returns when stopped (SIGTERM/SIGINT) or ``seconds`` have passed."""

    def __init__(self, cfg: PoseConfig, bus: BusConfig, *, instance: str | None = None) -> None:
        self.cfg = cfg
        self.bus = bus
        self.instance = instance
        try:
            self.model = PoseModel.load(cfg.model, threads=cfg.threads, seed=cfg.seed)
        except ModelError as e:
            raise StartupError(f"pose: {e}; give another --model folder") from None
        self.models = {FULL: self.model, **self._mag_model()}
        self.scheduler = ModeSwitchingScheduler(
            {mode: self._scheduler(model) for mode, model in self.models.items()}, cfg.mag_switch
        )
        self.svc: Service | None = None
        self._cond = threading.Condition()
        self._pending: list[Pending] = []
        self._first_pending: float | None = None
        self._pubs: dict[str, object] = {}
        self._last_t: dict[str, int] = {}
        self._arrived: dict[str, float] = {}  # monotonic time of each subject's last segments message
        self._first_t: dict[str, np.ndarray] = {}  # first 30 frame times of each subject stream (rate check)
        self._latency_ns: deque[int] = deque(maxlen=20_000)
        self._call_ms: deque[float] = deque(maxlen=2000)
        self._bad_logged = 0

    def _scheduler(self, model: PoseModel) -> OnlineScheduler:
        try:
            est = engine(model, self.cfg.window.samples, self.cfg.engine, self.cfg.masks)
        except ModelError as e:
            raise StartupError(f"pose: {e}; or set engine: window") from None
        return OnlineScheduler(
            est,
            self.cfg.window,
            kind=model.card.input_kind,
            rate_hz=model.card.rate_hz,
        )

    def _mag_model(self) -> dict[str, PoseModel]:
        """{MAG_FREE: the magnetometer-free model} (empty when cfg.mag_model is None); StartupError says what to fix."""
        cfg = self.cfg
        if cfg.mag_model is None:
            return {}
        try:
            m = PoseModel.load(cfg.mag_model, threads=cfg.threads, seed=cfg.seed)
        except ModelError as e:
            raise StartupError(f"pose: mag_model: {e}; give another mag_model folder, or mag_model: none") from None
        if m.card.input_kind != "3param_rate" or m.card.rate_hz != self.model.card.rate_hz:
            raise StartupError(
                f"pose: mag_model {cfg.mag_model} reads {m.card.input_kind} at {m.card.rate_hz:g} Hz; the "
                f"magnetometer-robust mode needs a 3param_rate model at the main model's {self.model.card.rate_hz:g} Hz"
            )
        return {MAG_FREE: m}

    # --- lifecycle

    def run(self, seconds: float | None = None) -> int:
        cfg = self.cfg
        self._warm_up()
        with Service("pose", bus=self.bus, instance=self.instance) as svc:
            self.svc = svc
            w = cfg.window
            svc.info.update(
                {
                    "shard": cfg.shard_text,
                    "subjects": ",".join(cfg.subjects),
                    "model_id": self.model.model_id,
                    "model": str(cfg.model),
                    "samples": str(w.samples),
                    "hop": str(w.hop),
                    "window": f"{w.past}/{w.future}",
                    "mag_model": self.models[MAG_FREE].model_id if MAG_FREE in self.models else "none",
                }
            )
            if cfg.source_file:
                svc.info["config"] = cfg.source_file
            svc.status_hooks.append(self._status_hook)
            subs = [
                declare_lossless_subscriber(svc.session, ke, self._on_segments, on_miss=self._on_miss)
                for ke in cfg.subscriptions()
            ]
            log.info(
                "pose: shard %s, model %s%s (M=%d, hop %d, window %d past/%d future), subscribed %s",
                cfg.shard_text,
                self.model.model_id,
                "" if self.model.card.trained else " (UNTRAINED)",
                w.samples,
                w.hop,
                w.past,
                w.future,
                ", ".join(cfg.subscriptions()),
            )
            deadline = None if seconds is None else time.monotonic() + seconds
            try:
                self._loop(deadline)
            finally:
                undeclare_all(subs)
                self._process(self._take())
                for subject in self.scheduler.subjects:
                    self._flush(subject, "stopping")
                self._status_hook(svc)
                log.info("pose: stopped; %d frame(s) published", svc.counters.get("frames_published"))
        return 0

    def _warm_up(self) -> None:
        """One model call before subscribing, so that the first frames do not wait for onnxruntime's set-up."""
        t0 = time.monotonic()
        for model in self.models.values():
            model.mc_run(np.zeros((self.cfg.window.samples, 8, 30), np.float32))
        shipped_maps()  # the joint-limit maps, loaded now rather than on the first frame
        log.debug("pose: model ready in %.2f s", time.monotonic() - t0)

    def _loop(self, deadline: float | None) -> None:
        svc = self.svc
        next_idle = time.monotonic() + 0.25
        while not svc.stopping and (deadline is None or time.monotonic() < deadline):
            batch = self._gather(0.1)
            if batch:
                self._process(batch)
            if time.monotonic() >= next_idle:
                next_idle = time.monotonic() + 0.25
                for subject in self.scheduler.subjects:
                    if self._idle_s(subject) > self.cfg.idle_s:
                        self._flush(subject, f"no segments for {self.cfg.idle_s:g} s")

    def _idle_s(self, subject: str) -> float:
        """Seconds since ``subject``'s last segments message arrived (in the subscriber thread, so that a long
        model call or a backlog here never makes a subject that still sends look gone)."""
        with self._cond:
            arrived = self._arrived.get(subject)
        return self.scheduler.idle_s(subject) if arrived is None else time.monotonic() - arrived

    # --- receiving (subscriber thread)

    def _on_segments(self, sample) -> None:
        svc = self.svc
        key = str(sample.key_expr)
        p = keys.parse(key)
        if p is None or p.kind != "segments":
            return
        if not self.cfg.owns(p.subject):
            svc.counters.inc("messages_other_shards")
            return
        recv = time.time_ns()
        svc.counters.inc("messages_in")
        try:
            seg = decode_segments(sample.payload.to_bytes())
        except Exception as e:  # noqa: BLE001 - a malformed message is counted and skipped
            svc.counters.inc("messages_bad")
            self._bad(f"pose: undecodable message on {key} skipped ({type(e).__name__}: {e})")
            return
        if len(seg) == 0:
            svc.counters.inc("messages_empty")
            return
        with self._cond:
            self._arrived[p.subject] = time.monotonic()
            self._pending.append(Pending(p.subject, seg, recv))
            if self._first_pending is None:
                self._first_pending = time.monotonic()
            self._cond.notify()

    def _on_miss(self, miss) -> None:
        self.svc.counters.inc("segment_messages_missed", miss.nb)
        self.svc.error(f"pose: {miss.nb} segments message(s) could not be recovered (source {miss.source})")

    def _bad(self, message: str) -> None:
        self._bad_logged += 1
        if self._bad_logged <= 3 or self._bad_logged % 1000 == 0:
            self.svc.error(message + (f" [{self._bad_logged} so far]" if self._bad_logged > 3 else ""))

    # --- gathering and processing (main thread)

    def _gather(self, timeout: float) -> list[Pending]:
        """Pending messages; once one arrived, wait up to ``batch_wait_ms`` for the other subjects' messages
        of the same tick, so that one model call serves them all."""
        with self._cond:
            if not self._pending:
                self._cond.wait(timeout)
                if not self._pending:
                    return []
            wait_until = (self._first_pending or time.monotonic()) + self.cfg.batch_wait_ms * 1e-3
            while not self.svc.stopping:
                now = time.monotonic()
                if now >= wait_until:
                    break
                self._cond.wait(wait_until - now)
            return self._take_locked()

    def _take(self) -> list[Pending]:
        with self._cond:
            return self._take_locked()

    def _take_locked(self) -> list[Pending]:
        out, self._pending, self._first_pending = self._pending, [], None
        return out

    def _process(self, batch: list[Pending]) -> None:
        c = self.svc.counters
        for m in batch:
            self._push(m)
        try:
            out = self.scheduler.step()
        except Exception as e:  # noqa: BLE001 - a failed model call must not stop the service
            self.svc.error(f"pose: a model call failed ({type(e).__name__}: {e}); their frames are dropped")
            log.debug("model failure", exc_info=True)
            for subject in self.scheduler.due():
                c.inc("frames_dropped_model_failure", self.scheduler.pending(subject))
                self.scheduler.drop(subject)
                self._last_t.pop(subject, None)
            return
        for subject, frames in out.items():
            self._publish(subject, frames)

    def _push(self, m: Pending) -> None:
        c = self.svc.counters
        seg, subject = m.seg, m.subject
        t = np.asarray(seg.t_ns, dtype=np.int64)
        last = self._last_t.get(subject)
        keep = np.ones(len(t), bool)
        # strictly increasing hub time within the subject (replayed history, duplicates)
        prev = last if last is not None else np.iinfo(np.int64).min
        for i, ti in enumerate(t):
            if ti <= prev:
                keep[i] = False
            else:
                prev = ti
        if not keep.any():
            c.inc("frames_out_of_order", len(t))
            return
        if not keep.all():
            c.inc("frames_out_of_order", int((~keep).sum()))
        new = subject not in self.scheduler.subjects
        mode = None if new else self.scheduler.mode(subject)
        try:
            self.scheduler.push(
                subject,
                t[keep],
                seg.q_world_from_segment[keep],
                sensor_names(seg.segments, seg.sensors),
                stale=None if seg.stale is None else seg.stale[keep],
                sigma=None if seg.sigma is None else seg.sigma[keep],
                rx_ns=m.recv_ns if seg.rx_ns is None else seg.rx_ns[keep],
                mag_disturbed=None if seg.mag_disturbed is None else seg.mag_disturbed[keep],
            )
        except (FeatureError, ValueError, IndexError) as e:
            c.inc("messages_bad")
            self._bad(f"pose: segments of {subject} skipped ({e})")
            return
        self._last_t[subject] = int(t[keep][-1])
        c.inc("frames_in", int(keep.sum()))
        self._check_rate(subject, t[keep])
        if new:
            c.inc("subjects_seen")
            log.info("pose: new subject %s", subject)
        elif self.scheduler.mode(subject) != mode:
            self._mode_switched(subject, int(t[keep][-1]))

    def _mode_switched(self, subject: str, t_ns: int) -> None:
        mode = self.scheduler.mode(subject)
        self.svc.counters.inc("mode_switches")
        why = "magnetometer disturbed" if mode == MAG_FREE else "magnetometers clear again"
        self.svc.publish_event(
            subject,
            Event.MODE_SWITCHED,
            f"pose: {subject}: {why}, poses from {self.models[mode].model_id} ({mode})",
            t_ns=t_ns,
            labels={"mode": mode, "model_id": self.models[mode].model_id},
        )

    def _check_rate(self, subject: str, t: np.ndarray) -> None:
        """Say once per subject stream when its frame rate is not the model's (±10 %, over its first 30 frames)."""
        first = self._first_t.get(subject)
        if first is not None and first.size >= 30:
            return  # checked already
        first = self._first_t[subject] = np.concatenate([first if first is not None else t[:0], t])[:30]
        if first.size < 30:
            return
        rate = 1e9 / float(np.median(np.diff(first)))
        want = self.model.card.rate_hz
        if abs(rate - want) > 0.1 * want:
            self.svc.counters.inc("subjects_rate_mismatch")
            self.svc.error(
                f"pose: {subject} sends segments at {rate:.1f} Hz, the model expects {want:g} Hz; poses are "
                "computed as if the frames were at the model's rate (resample upstream)"
            )

    def _flush(self, subject: str, why: str) -> None:
        try:
            frames = self.scheduler.flush(subject)
        except Exception as e:  # noqa: BLE001
            self.svc.error(f"pose: flushing {subject} failed ({type(e).__name__}: {e})")
            frames = None
        if frames is not None:
            self._publish(subject, frames)
        self.scheduler.drop(subject)
        self._last_t.pop(subject, None)
        self._first_t.pop(subject, None)
        self.svc.counters.inc("subjects_gone")
        log.info("pose: subject %s gone (%s)", subject, why)

    def _publish(self, subject: str, fr: PoseFrames) -> None:
        pub = self._pubs.get(subject)
        if pub is None:
            pub = self._pubs[subject] = declare_lossless_publisher(
                self.svc.session, keys.pose(subject), cache_samples=POSE_CACHE
            )
        rotvec = fr.joint_rotvec()
        sa, se = fr.sigmas()
        bits = fr.uncertain()
        implausible = implausible_joints(rotvec)  # learned joint limits (docs/limits.md)
        flags = fr.all_flags() | limit_flags(implausible)
        mode = self.scheduler.mode(subject)  # of the model that computed fr (imocap.core.pose.switching)
        model_id = self.models[mode].model_id
        for i in range(len(fr)):
            f = int(flags[i])
            now = time.time_ns()
            msg = Pose(
                subject=subject,
                t_ns=int(fr.t_ns[i]),
                joint_rotvec=rotvec[i],
                sigma_aleatoric=sa[i],
                sigma_epistemic=se[i],
                mode=mode if mode == MAG_FREE else "degraded" if f & PoseFlag.SENSOR_MISSING else "full",
                model_id=model_id,
                latency_ns=max(0, now - int(fr.rx_ns[i])),
                flags=f,
                uncertain_joints=int(bits[i]),
                implausible_joints=int(implausible[i]),
            )
            pub.put(encode_pose(msg))
            self._latency_ns.append(now - int(fr.rx_ns[i]))
        self.svc.counters.inc("frames_published", len(fr))

    # --- health

    def _status_hook(self, svc: Service) -> None:
        s = self.scheduler
        svc.counters.update({"model_calls": s.calls, "windows_run": s.rows})
        svc.info["mag_free_subjects"] = ",".join(k for k, m in s.modes().items() if m == MAG_FREE)
        svc.info["active_subjects"] = ",".join(s.subjects)
        svc.rates["subjects"] = float(len(s.subjects))
        svc.rates["model_s_total"] = float(s.model_s)
        lat = np.array(self._latency_ns, dtype=np.int64)
        if lat.size:
            svc.rates["latency_ms_p50"] = float(np.percentile(lat, 50) * 1e-6)
            svc.rates["latency_ms_p99"] = float(np.percentile(lat, 99) * 1e-6)
