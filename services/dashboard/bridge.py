"""The dashboard's side of the bus: plain subscribers (it watches, it recovers nothing) and the queries it asks.

Declared: the liveliness token ``imocap/alive/dashboard/<instance>`` (``imocap health dashboard``).
Subscribed: ``mocap/*/*/pose`` (PoseFrame), ``.../segments`` (SegmentFrames: sensors, stale and magnetometer flags),
``.../events`` (Event), ``imocap/status/**`` (Status) and the liveliness tokens ``imocap/alive/**``. Each callback
decodes, updates :class:`~services.dashboard.state.BusState` and hands JSON text to the
:class:`~services.dashboard.fanout.Fanout`; none of them waits for a browser, so the lossless publishers upstream
are never held back by the dashboard.

Asked on demand (blocking; the app runs them in a worker thread): the anatomy service's guided calibration
(``mocap/<site>/<person>/anatomy/calibrate?action=…``) and the store's history (``.../history``).
"""

from __future__ import annotations

import json
import logging
import time

import numpy as np
from google.protobuf.json_format import MessageToDict

from imocap.bus import codec, keys
from imocap.bus.config import BusConfig, instance_name
from imocap.bus.session import open_session
from imocap.core.pose.clinical import pose_joint_angles
from services.dashboard.fanout import Fanout
from services.dashboard.state import BusState

log = logging.getLogger("imocap.dashboard")

CALIBRATION_ACTIONS = ("start", "capture", "status", "accept", "cancel")


class BridgeError(ValueError):
    """A request the bridge cannot carry out; the message says why (shown on the page)."""


def pose_message(p: codec.Pose, sigma_total: np.ndarray) -> dict:
    """A PoseFrame for the page: exp-maps rounded to 1e-4 rad, per-joint σ (largest component, deg)."""
    sig = np.degrees(np.nanmax(sigma_total, axis=1)) if np.isfinite(sigma_total).any() else np.full(24, np.nan)
    return {
        "type": "pose",
        "subject": p.subject,
        "t_ns": int(p.t_ns),
        "rv": np.round(p.joint_rotvec.ravel(), 4).tolist(),
        "sigma_deg": [None if not np.isfinite(v) else round(float(v), 1) for v in sig],
        "implausible": int(p.implausible_joints),
        "uncertain": int(p.uncertain_joints),
        "mode": p.mode,
        "model_id": p.model_id,
        "flags": int(p.flags),
        "latency_ms": round(p.latency_ns / 1e6, 1),
        "bridge_ms": round(time.time() * 1e3, 1),
    }


def angles_message(subject: str, t_ns: np.ndarray, rv: np.ndarray, sigma: np.ndarray, joints) -> dict:
    """Clinical (ISB) angles of poses for the curves: per joint, [T][3] angle and σ in degrees."""
    ca = pose_joint_angles(rv, sigma, joints)
    out = {}
    for k, name in enumerate(ca.joints):
        out[name] = {
            "sequence": ca.sequences[k],
            "names": list(ca.names[k]),
            "deg": np.round(np.degrees(ca.angles[:, k]), 2).tolist(),
            "sigma_deg": np.round(np.nan_to_num(np.degrees(ca.sigma[:, k]), nan=-1.0), 2).tolist(),
        }
    return {"type": "angles", "subject": subject, "t_s": np.round(t_ns / 1e9, 4).tolist(), "joints": out}


def event_message(e) -> dict:
    return {
        "type": "event",
        "subject": e.subject,
        "kind": codec.Event.Kind.Name(e.kind),
        "message": e.message,
        "sensor": e.sensor,
        "wall_ms": e.wall_ns // 1_000_000,
    }


class Bridge:
    """Zenoh session + subscriptions feeding ``state`` and ``fanout``. ``open()`` then ``close()``."""

    def __init__(self, bus: BusConfig, state: BusState, fanout: Fanout) -> None:
        self.bus, self.state, self.fanout = bus, state, fanout
        self.session = None
        self.instance = instance_name()
        self._token = None
        self._subs: list = []
        self.bad_messages = 0

    def open(self, stop=None) -> None:
        """Join the bus (retrying until ``stop`` is set, see open_session) and subscribe."""
        z = open_session(self.bus, stop=stop, who="dashboard")
        self._subs = [
            z.declare_subscriber(keys.pattern("pose"), self._on_pose),
            z.declare_subscriber(keys.pattern("segments"), self._on_segments),
            z.declare_subscriber(keys.pattern("events"), self._on_event),
            z.declare_subscriber("imocap/status/**", self._on_status),
            z.liveliness().declare_subscriber("imocap/alive/**", self._on_alive, history=True),
        ]
        self._token = z.liveliness().declare_token(keys.alive("dashboard", self.instance))
        self.session = z

    def close(self) -> None:
        for s in self._subs:
            try:
                s.undeclare()
            except Exception:  # noqa: BLE001 - closing anyway
                pass
        self._subs = []
        if self._token is not None:
            self._token.undeclare()
            self._token = None
        if self.session is not None:
            self.session.close()
            self.session = None

    def routers(self) -> int:
        """How many routers the session is connected to now (0: the bus is down for us)."""
        try:
            return len(list(self.session.info.routers_zid())) if self.session is not None else 0
        except Exception:  # noqa: BLE001
            return 0

    # --- callbacks (Zenoh threads): decode, remember, hand on; never wait

    def _decode(self, sample):
        try:
            return codec.decode(str(sample.key_expr), sample.payload.to_bytes())
        except codec.CodecError as e:
            self.bad_messages += 1
            if self.bad_messages <= 3:
                log.warning("dashboard: ignored a message: %s", e)
            return None

    def _on_pose(self, sample) -> None:
        p = self._decode(sample)
        if p is not None:
            sig = self.state.on_pose(p)
            self.fanout.publish(json.dumps(pose_message(p, sig)), subject=p.subject)

    def _on_segments(self, sample) -> None:
        seg = self._decode(sample)
        if seg is not None:
            self.state.on_segments(seg)

    def _on_event(self, sample) -> None:
        e = self._decode(sample)
        if e is not None:
            msg = event_message(e)
            self.state.on_event(e.subject, msg)
            self.fanout.publish(json.dumps(msg))

    def _on_status(self, sample) -> None:
        s = self._decode(sample)
        if s is not None:
            self.state.on_status(MessageToDict(s, preserving_proto_field_name=True))

    def _on_alive(self, sample) -> None:
        p = keys.parse(str(sample.key_expr))
        parts = str(sample.key_expr).split("/")
        if p is None and len(parts) != 4:
            return
        service, instance = parts[2], parts[3]
        import zenoh

        self.state.on_alive(service, instance, sample.kind == zenoh.SampleKind.PUT)

    # --- queries (blocking: call from a worker thread)

    def calibrate(self, subject: str, action: str, timeout: float = 5.0) -> dict:
        """One step of the anatomy service's guided calibration; its JSON reply, or {"error": ...}."""
        keys.validate_subject(subject)
        if action not in CALIBRATION_ACTIONS:
            raise BridgeError(f"unknown calibration action {action!r}; one of {', '.join(CALIBRATION_ACTIONS)}")
        replies = list(self.session.get(f"{keys.anatomy_calibrate(subject)}?action={action}", timeout=timeout))
        for r in replies:
            if r.ok is not None:
                return json.loads(r.ok.payload.to_bytes())
        return {
            "error": f"no anatomy service answered for {subject} within {timeout:g} s: is it running, and do the "
            "access rules let this dashboard query .../anatomy/calibrate? (docs/security.md)"
        }
