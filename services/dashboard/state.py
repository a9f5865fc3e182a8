"""What the bus has said, kept for the page: services (liveliness + status), subjects (poses, segments, events).

Written from Zenoh callback threads, read by the server's loop, under one lock; every method is short. Times
are this host's wall clock (``time.time()``, s) when something was heard, so "down" means "silent for longer
than ``live_after_s``" whatever the sender's clock says.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from imocap.bus.codec import Pose, Segments


@dataclass
class ServiceSeen:
    """service/instance: names; alive: its liveliness token exists; status: the last Status as a dict."""

    service: str
    instance: str
    alive: bool = False
    status: dict = field(default_factory=dict)
    heard_s: float = 0.0


class PoseBuffer:
    """The last ``capacity`` poses of one subject: t_ns [N], joint_rotvec and total σ [N, 24, 3] rad."""

    def __init__(self, capacity: int) -> None:
        self.t_ns = np.zeros(capacity, np.int64)
        self.rv = np.zeros((capacity, 24, 3))
        self.sigma = np.full((capacity, 24, 3), np.nan)
        self.n = 0  # poses ever added

    def add(self, p: Pose, sigma_total: np.ndarray) -> None:
        i = self.n % len(self.t_ns)
        self.t_ns[i], self.rv[i], self.sigma[i] = p.t_ns, p.joint_rotvec, sigma_total
        self.n += 1

    def since(self, n0: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """(t_ns, rv, sigma) of the poses added after the n0-th (at most ``capacity``, in order), and n now."""
        cap = len(self.t_ns)
        k = min(self.n - n0, cap, self.n)
        idx = np.arange(self.n - k, self.n) % cap
        return self.t_ns[idx], self.rv[idx], self.sigma[idx], self.n


@dataclass
class SubjectSeen:
    """One subject as the page lists it; ``poses`` is its recent history."""

    id: str
    poses: PoseBuffer
    pose_s: float = 0.0
    pose_times: deque = field(default_factory=lambda: deque(maxlen=120))
    mode: str = ""
    model_id: str = ""
    flags: int = 0
    implausible: int = 0
    segments_s: float = 0.0
    sensors: list[dict] = field(default_factory=list)
    calibration: str = ""
    events: deque = field(default_factory=lambda: deque(maxlen=20))


def total_sigma(p: Pose) -> np.ndarray:
    """[24, 3] rad √(σ_a² + σ_e²), NaN when the frame has neither."""
    a = np.zeros((24, 3)) if p.sigma_aleatoric is None else p.sigma_aleatoric
    e = np.zeros((24, 3)) if p.sigma_epistemic is None else p.sigma_epistemic
    if p.sigma_aleatoric is None and p.sigma_epistemic is None:
        return np.full((24, 3), np.nan)
    return np.sqrt(a**2 + e**2)


class BusState:
    """Services and subjects heard on the bus (thread-safe)."""

    def __init__(self, keep_frames: int, live_after_s: float) -> None:
        self.keep_frames = keep_frames
        self.live_after_s = live_after_s
        self.lock = threading.Lock()
        self.services: dict[str, ServiceSeen] = {}
        self.subjects: dict[str, SubjectSeen] = {}
        self.routers = 0

    def subject(self, sid: str) -> SubjectSeen:
        s = self.subjects.get(sid)
        if s is None:
            s = self.subjects[sid] = SubjectSeen(sid, PoseBuffer(self.keep_frames))
        return s

    def _service(self, service: str, instance: str) -> ServiceSeen:
        k = f"{service}/{instance}"
        if k not in self.services:
            self.services[k] = ServiceSeen(service, instance)
        return self.services[k]

    def on_alive(self, service: str, instance: str, alive: bool) -> None:
        with self.lock:
            sv = self._service(service, instance)
            sv.alive, sv.heard_s = alive, time.time()

    def on_status(self, status: dict) -> None:
        with self.lock:
            sv = self._service(status.get("service", "?"), status.get("instance", "?"))
            sv.status, sv.heard_s = status, time.time()

    def on_pose(self, p: Pose) -> np.ndarray:
        """Keep a pose; returns its total σ [24, 3]."""
        sig = total_sigma(p)
        with self.lock:
            s = self.subject(p.subject)
            now = time.time()
            s.pose_s = now
            s.pose_times.append(now)
            s.mode, s.model_id, s.flags, s.implausible = p.mode, p.model_id, p.flags, p.implausible_joints
            s.poses.add(p, sig)
        return sig

    def on_segments(self, seg: Segments) -> None:
        """The newest frame's per-sensor state: stale, magnetometer disturbed, σ."""
        last = len(seg) - 1
        if last < 0:
            return
        sensors = []
        for k, name in enumerate(seg.segments):
            sensors.append(
                {
                    "segment": name,
                    "sensor": seg.sensors[k] if k < len(seg.sensors) else name,
                    "stale": bool(seg.stale[last, k]) if seg.stale is not None else False,
                    "mag_disturbed": bool(seg.mag_disturbed[last, k]) if seg.mag_disturbed is not None else False,
                    "sigma_deg": round(float(np.degrees(seg.sigma[last, k])), 2) if seg.sigma is not None else None,
                }
            )
        with self.lock:
            s = self.subject(seg.subject)
            s.segments_s, s.sensors, s.calibration = time.time(), sensors, seg.calibration

    def on_event(self, subject: str, event: dict) -> None:
        with self.lock:
            self.subject(subject).events.append(event)

    def overview(self) -> dict:
        """The page's list: bus, services, subjects, each with a live flag (JSON-able)."""
        now = time.time()
        with self.lock:
            services = [
                {
                    "service": sv.service,
                    "instance": sv.instance,
                    "alive": sv.alive,
                    "state": sv.status.get("state", ""),
                    "rates": sv.status.get("rates", {}),
                    "errors": sv.status.get("recent_errors", [])[-2:],
                    "age_s": round(now - sv.heard_s, 1),
                }
                for sv in sorted(self.services.values(), key=lambda v: (v.service, v.instance))
            ]
            subjects = [self._subject_view(s, now) for s in sorted(self.subjects.values(), key=lambda v: v.id)]
            return {"type": "overview", "bus": {"routers": self.routers}, "services": services, "subjects": subjects}

    def _subject_view(self, s: SubjectSeen, now: float) -> dict:
        recent = [t for t in s.pose_times if now - t < 2.0]
        seg_live = now - s.segments_s < self.live_after_s
        return {
            "id": s.id,
            "live": now - s.pose_s < self.live_after_s,
            "pose_age_s": round(now - s.pose_s, 1) if s.pose_s else None,
            "pose_hz": round(len(recent) / 2.0, 1),
            "mode": s.mode,
            "model_id": s.model_id,
            "flags": s.flags,
            "calibration": s.calibration,
            "segments_live": seg_live,
            "sensors": s.sensors if seg_live else [{**x, "stale": True} for x in s.sensors],
            "events": list(s.events)[-5:],
        }
