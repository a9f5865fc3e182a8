"""The anatomy adapter: sensor orientations → body-segment orientations (and joint angles) per subject.

Subscribes ``mocap/<site>/<person>/imu/<sensor>/orientation`` (lossless) for the subjects whose id
hashes to this replica (``--shard i/n``). A subject is first calibrated (guided over the queryable
``.../anatomy/calibrate``, or automatically from its first still I-pose, or restored from the calibration
kept on disk); then every orientation goes into the replica's
:class:`~imocap.core.anatomy.bank.SegmentTrackerBank` (all subjects stepped together, each as a
:class:`~imocap.core.anatomy.timeline.SegmentTracker` would be), and each tick publishes the frames that
became complete on ``.../segments`` (SegmentFrames, 60 Hz on hub time) and, where adjacent segments exist,
``.../joints``. Calibration steps and drift corrections are Events on ``.../events``. No algorithm lives
here: it is imocap.core.anatomy.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections import deque

import numpy as np

from imocap.bus import keys
from imocap.bus.codec import (
    Event,
    Orientations,
    Segments,
    decode_orientation,
    decode_orientation_bundle,
    encode_segments,
)
from imocap.bus.config import BusConfig
from imocap.bus.lossless import declare_lossless_publisher, declare_lossless_subscriber
from imocap.bus.service import Service, undeclare_all
from imocap.core.anatomy.bank import SegmentTrackerBank
from imocap.core.anatomy.calibration import AnatomyCalibration, calibrate_static
from imocap.core.anatomy.capture import CaptureParams, StillWindow
from imocap.core.anatomy.mag_flags import MagFlagHold
from imocap.core.body.sites import SENSOR_NAMES
from services.anatomy.calibration_store import CalibrationStore
from services.anatomy.config import AnatomyConfig
from services.anatomy.guided import ACTIONS, Guided, GuidedError

log = logging.getLogger("imocap.anatomy")

TICK_S = 0.02


class Subject:
    """One subject's calibration workflow and publishers (its tracking lives in the service's bank)."""

    def __init__(self, name: str, service: Anatomy) -> None:
        self.name = name
        self.sensors: tuple[str, ...] = SENSOR_NAMES
        cfg = service.cfg
        self.guided = Guided(self.sensors, self._calibrate, CaptureParams(still_s=cfg.still_s))
        self.calibration: AnatomyCalibration | None = None
        self.heard: set[str] = set()
        self.rx_newest = 0
        self.pub = None
        self.mag: MagFlagHold | None = None  # fusion's MAG_DISTURBED bits, from calibration on

    def _calibrate(self, w: StillWindow) -> AnatomyCalibration:
        return calibrate_static(w.q_world_from_sensor, self.sensors, t_ns=w.t_ns, subject_id=self.name)

    def use(self, cal: AnatomyCalibration, bank: SegmentTrackerBank) -> None:
        self.calibration = cal
        bank.add(self.name, cal)  # a recalibrated subject starts afresh
        self.mag = MagFlagHold(cal.sensors)

    @property
    def missing(self) -> tuple[str, ...]:
        return tuple(s for s in self.sensors if s not in self.heard)

    @property
    def calibration_id(self) -> str:
        c = self.calibration
        return "" if c is None else f"{c.method}@{c.t_ns}"


class Anatomy:
    """One anatomy replica. ``run()`` returns when stopped (SIGTERM/SIGINT) or ``seconds`` have passed."""

    def __init__(self, cfg: AnatomyConfig, bus: BusConfig, *, instance: str | None = None) -> None:
        self.cfg = cfg
        self.bus = bus
        self.instance = instance
        self.store = CalibrationStore(cfg.state_dir)
        self.svc: Service | None = None
        self.subjects: dict[str, Subject] = {}
        self.bank = SegmentTrackerBank(SENSOR_NAMES, rate_hz=cfg.rate_hz, stale_after_s=cfg.stale_after_s)
        self._inbox: deque[Orientations] = deque()
        self._lock = threading.RLock()  # subjects are touched by the tick and by calibration queries
        self._unknown_logged: set[tuple[str, str]] = set()

    # --- lifecycle

    def run(self, seconds: float | None = None) -> int:
        cfg = self.cfg
        with Service("anatomy", bus=self.bus, instance=self.instance) as svc:
            self.svc = svc
            svc.info.update({"shard": cfg.shard_text, "subjects": ",".join(cfg.subjects), "rate_hz": str(cfg.rate_hz)})
            svc.info["state_dir"] = str(cfg.state_dir) if cfg.state_dir else "none"
            subs = [
                declare_lossless_subscriber(svc.session, ke, self._on_orientation, on_miss=self._on_miss)
                for ke in cfg.subscriptions()
            ]
            queryables = [svc.session.declare_queryable(ke, self._on_calibrate) for ke in cfg.calibrate_keys()]
            log.info(
                "anatomy: shard %s, subscribed %s; calibrations %s; auto-calibration %s",
                cfg.shard_text,
                ", ".join(cfg.subscriptions()),
                f"in {cfg.state_dir}" if cfg.state_dir else "not kept",
                "on" if cfg.auto_calibrate else "off",
            )
            deadline = None if seconds is None else time.monotonic() + seconds
            try:
                while not svc.stopping and (deadline is None or time.monotonic() < deadline):
                    svc.wait(TICK_S)
                    try:
                        self.tick()
                    except Exception as e:  # noqa: BLE001 - one bad tick must not stop the service
                        svc.error(f"anatomy: a tick failed ({type(e).__name__}: {e}); going on")
                        log.debug("tick failure", exc_info=True)
            finally:
                undeclare_all([*queryables, *subs])
                self.tick()
                log.info("anatomy: stopped; %d frame(s) published", svc.counters.get("frames_published"))
        return 0

    # --- receiving (subscriber thread)

    def _on_orientation(self, sample) -> None:
        svc = self.svc
        p = keys.parse(str(sample.key_expr))
        if p is None or p.kind not in ("orientation", "orientation_bundle") or not self.cfg.owns(p.subject):
            return
        try:
            payload = sample.payload.to_bytes()
            bundled = p.kind == "orientation_bundle"
            got = decode_orientation_bundle(payload) if bundled else [decode_orientation(payload)]
            for o in got:
                if o.q_world_from_sensor.shape[0] and not np.all(np.isfinite(o.q_world_from_sensor)):
                    raise ValueError(f"non-finite quaternions of {o.sensor or p.sensor}")
        except Exception as e:  # noqa: BLE001 - garbage on the bus is counted, never fatal
            svc.counters.inc("messages_bad")
            svc.error(f"anatomy: unreadable orientation on {sample.key_expr} ({e}); skipped")
            return
        for o in got:
            o.subject = p.subject  # the key is authoritative
            if p.sensor is not None:
                o.sensor = p.sensor
        svc.counters.inc("messages_in")
        svc.counters.inc("samples_in", sum(len(o) for o in got))
        self._inbox.extend(got)

    def _on_miss(self, miss) -> None:
        self.svc.counters.inc("messages_missed", miss.nb)
        self.svc.error(f"anatomy: {miss.nb} orientation message(s) lost upstream (source {miss.source})")

    # --- the tick (main thread)

    def subject(self, name: str) -> Subject:
        s = self.subjects.get(name)
        if s is None:
            s = self.subjects[name] = Subject(name, self)
            cal, problem = self.store.load(name, s.sensors)
            if problem:
                self.svc.error(f"anatomy: {problem}")
            if cal is not None:
                s.use(cal, self.bank)
                self._event(s, Event.CALIBRATION_ACCEPTED, f"anatomy: {name}: calibration restored from disk", cal)
            elif self.cfg.auto_calibrate:
                s.guided.start()
                log.info("anatomy: %s: auto-calibration waiting for a still I-pose", name)
        return s

    def tick(self) -> None:
        with self._lock:
            while self._inbox:
                self._feed(self._inbox.popleft())
            for s in self.subjects.values():
                if s.guided.state == "waiting" and self.cfg.auto_calibrate and s.calibration is None:
                    self._auto_capture(s)
            for name, block in self.bank.pull().items():
                self._publish(self.subjects[name], block)

    def _feed(self, o: Orientations) -> None:
        s = self.subject(o.subject)
        if o.sensor not in s.sensors:
            if (o.subject, o.sensor) not in self._unknown_logged:
                self._unknown_logged.add((o.subject, o.sensor))
                self.svc.error(
                    f"anatomy: {o.subject}: sensor '{o.sensor}' has no body site "
                    f"(known: {', '.join(s.sensors)}); ignored"
                )
            self.svc.counters.inc("samples_unknown_sensor", len(o))
            return
        s.heard.add(o.sensor)
        if o.rx_ns is not None and len(o):
            s.rx_newest = max(s.rx_newest, int(o.rx_ns.max()))
        s.guided.push(o.sensor, o.t_ns, o.q_world_from_sensor, o.flags)
        if s.calibration is not None:
            try:
                self.bank.push(s.name, o.sensor, o.t_ns, o.q_world_from_sensor, o.cov)
                s.mag.push(o.sensor, o.t_ns, o.flags)
            except ValueError as e:
                self.svc.counters.inc("samples_refused", len(o))
                self.svc.error(f"anatomy: {o.subject}/{o.sensor}: {e}; samples skipped")

    def _auto_capture(self, s: Subject) -> None:
        before = s.guided.rejections
        s.guided.capture(s.missing)
        if s.guided.rejections > before:
            self._event(s, Event.CALIBRATION_REJECTED, f"anatomy: {s.name}: {s.guided.message}")
        if s.guided.state == "captured":
            self._accept(s)

    def _accept(self, s: Subject) -> AnatomyCalibration:
        cal = s.guided.accept()
        s.use(cal, self.bank)
        problem = self.store.save(s.name, cal)
        if problem:
            self.svc.error(f"anatomy: {problem}")
        self._event(s, Event.CALIBRATION_ACCEPTED, f"anatomy: {s.name}: calibration accepted ({cal.method})", cal)
        return cal

    def _event(self, s: Subject, kind: int, message: str, cal: AnatomyCalibration | None = None) -> None:
        values = {} if cal is None else {k: float(v) for k, v in cal.quality.items()}
        self.svc.publish_event(s.name, kind, message, t_ns=0 if cal is None else int(cal.t_ns), values=values)

    def _publish(self, s: Subject, block) -> None:
        if len(block.t_ns) == 0:
            return
        if s.pub is None:
            s.pub = declare_lossless_publisher(self.svc.session, keys.segments(s.name))
        T = len(block.t_ns)
        msg = Segments(
            subject=s.name,
            segments=list(block.segments),
            sensors=list(block.sensors),
            t_ns=block.t_ns,
            q_world_from_segment=block.q_world_from_segment,
            sigma=block.sigma,
            stale=block.stale,
            rx_ns=np.full(T, s.rx_newest, np.int64),
            calibration=s.calibration_id,
            mag_disturbed=s.mag.on_grid(block.t_ns),
        )
        s.pub.put(encode_segments(msg))
        self.svc.counters.inc("frames_published", T)
        self.svc.counters.inc("frames_stale", int(np.any(block.stale, axis=1).sum()))
        self.svc.counters.inc("frames_mag_disturbed", int(np.any(msg.mag_disturbed, axis=1).sum()))
        for ev in block.events:
            self._drift_event(s, ev)

    def _drift_event(self, s: Subject, ev: dict) -> None:
        """Publish a tracker event: a drift correction (eq. 5.10) or a time jump of the input."""
        if ev.get("kind") == "time_jump":
            self.svc.counters.inc("time_jumps")
            self.svc.error(f"anatomy: {s.name}: hub time jumped; {ev.get('skipped_frames', 0)} frame(s) skipped")
            return
        angle, sensor = float(ev.get("angle_rad", 0.0)), str(ev.get("sensor", ""))
        self.svc.counters.inc("drift_corrections")
        self.svc.publish_event(
            s.name,
            Event.DRIFT_CORRECTION_APPLIED,
            f"anatomy: {s.name}: drift correction of {np.degrees(angle):.2f}° applied to {sensor}",
            sensor=sensor,
            t_ns=int(ev.get("t_ns", 0)),
            values={"angle_rad": angle},
            labels={"segment": str(ev.get("segment", ""))},
        )

    # --- guided calibration (queryable thread)

    def _on_calibrate(self, query) -> None:
        p = keys.parse(str(query.key_expr))
        if p is None or not self.cfg.owns(p.subject):
            return  # another replica answers
        action = _action_of(query)
        try:
            reply = self.calibrate(p.subject, action)
        except GuidedError as e:
            reply = {"error": str(e)}
        query.reply(str(query.key_expr), json.dumps(reply))

    def calibrate(self, subject: str, action: str) -> dict:
        """One step of the guided calibration of ``subject``: start, capture, status, accept or cancel."""
        if action not in ACTIONS:
            raise GuidedError(f"unknown calibration action '{action}'; send one of {', '.join(ACTIONS)}")
        with self._lock:
            s = self.subject(subject)
            g = s.guided
            if action == "start":
                return g.start()
            if action == "capture":
                out = g.capture(s.missing)
                if g.state == "waiting" and g.message.startswith("calibration refused"):
                    self._event(s, Event.CALIBRATION_REJECTED, f"anatomy: {s.name}: {g.message}")
                return out
            if action == "accept":
                self._accept(s)
            elif action == "cancel":
                return g.cancel()
            out = g.status()
            out["calibrated"] = s.calibration is not None
            out["missing_sensors"] = list(s.missing)
            return out


def _action_of(query) -> str:
    """The action of a calibration query: its parameters (``?action=start`` or ``?start``) or a JSON payload."""
    params = str(query.parameters or "")
    for part in params.replace(";", "&").split("&"):
        k, _, v = part.partition("=")
        if k.strip() == "action":
            return v.strip()
        if k.strip() in ACTIONS and not v:
            return k.strip()
    payload = query.payload
    if payload is not None:
        try:
            return str(json.loads(payload.to_bytes() or b"{}").get("action", "status"))
        except (ValueError, AttributeError):
            return "invalid payload"
    return "status"
