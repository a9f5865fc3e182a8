"""Live Foxglove WebSocket bridge: chosen ``mocap/**`` keys to Foxglove (foxglove-sdk, optional extra ``foxglove``).

Each bus key becomes a Foxglove channel of the same name with its protobuf schema (the payload is passed
through untouched); each subject's poses also feed ``foxglove/<site>/<person>/skeleton``
(foxglove.FrameTransforms) at ``skeleton_hz``. Log times and the skeleton's stamps are receive times, so
Foxglove's live view lines them up. A plain subscriber: the bridge is for watching, it recovers nothing,
and its callback only hands bytes to the SDK (Rust), so it does not hold back the lossless publishers.
"""

from __future__ import annotations

import logging
import threading
import time

from imocap.bus import keys
from imocap.bus.codec import PoseFrame
from imocap.bus.config import BusConfig
from imocap.bus.session import open_session
from imocap.core.store import foxglove as fox
from services.store.schemas import schema_for

log = logging.getLogger("imocap.store")


class BridgeError(RuntimeError):
    """The bridge cannot start; the message says what to do."""


class Bridge:
    """Bus → Foxglove WebSocket server. ``run()`` returns when ``stop`` is set or after ``seconds``."""

    def __init__(
        self,
        bus: BusConfig,
        keyexprs: list[str],
        *,
        host: str = "127.0.0.1",
        port: int = 8765,
        skeleton_hz: float = 20.0,
    ) -> None:
        try:
            import foxglove
        except ImportError:
            raise BridgeError(
                "the Foxglove bridge needs foxglove-sdk: pip install 'imocap[foxglove]' (or pip install foxglove-sdk)"
            ) from None
        self._fg = foxglove
        self.bus, self.keyexprs, self.host, self.port = bus, keyexprs, host, port
        self.skeleton_hz = skeleton_hz
        self._channels: dict[str, object] = {}
        self._skeletons: dict[str, tuple[fox.SkeletonEncoder, list[int]]] = {}
        self._lock = threading.Lock()
        self.messages = 0
        self.server = None

    def _channel(self, topic: str):
        ch = self._channels.get(topic)
        if ch is None:
            with self._lock:
                ch = self._channels.get(topic)
                if ch is None:
                    spec = schema_for(topic)
                    schema = self._fg.Schema(name=spec.name, encoding=spec.encoding, data=spec.data)
                    ch = self._channels[topic] = self._fg.Channel(
                        topic, schema=schema, message_encoding=spec.message_encoding
                    )
        return ch

    def _on_sample(self, sample) -> None:
        topic = str(sample.key_expr)
        name = keys.message_for_key(topic)
        if name is None:
            return
        rx = time.time_ns()
        data = sample.payload.to_bytes()
        self._channel(topic).log(data, log_time=rx)
        self.messages += 1
        if name == "PoseFrame" and self.skeleton_hz > 0:
            self._skeleton(topic, data, rx)

    def _skeleton(self, topic: str, data: bytes, rx: int) -> None:
        subject = keys.parse(topic).subject
        enc = self._skeletons.get(subject)
        if enc is None:
            enc = self._skeletons[subject] = (fox.SkeletonEncoder(subject), [0])
        if rx - enc[1][0] < 1e9 / self.skeleton_hz:
            return
        enc[1][0] = rx
        try:
            pose = PoseFrame.FromString(data)
            frame = enc[0].encode(rx, pose.joint_rotvec, pose.root_position or None)
        except (ValueError, IndexError):
            return
        self._channel(fox.topic(subject)).log(frame, log_time=rx)

    def run(self, stop: threading.Event, seconds: float | None = None) -> int:
        try:
            self.server = self._fg.start_server(name="imocap", host=self.host, port=self.port)
        except Exception as e:  # noqa: BLE001 - the SDK's error names the cause (address in use, ...)
            raise BridgeError(f"bridge: cannot listen on {self.host}:{self.port} ({e}); pick another --port") from None
        session = open_session(self.bus, stop=stop, who="bridge")
        subs = []
        try:
            subs = [session.declare_subscriber(ke, self._on_sample) for ke in self.keyexprs]
            log.info(
                "bridge: serving %s to Foxglove on ws://%s:%d (open connection → Foxglove WebSocket)",
                ", ".join(self.keyexprs),
                self.host,
                self.server.port,
            )
            deadline = None if seconds is None else time.monotonic() + seconds
            while not stop.wait(0.2):
                if deadline is not None and time.monotonic() >= deadline:
                    break
        finally:
            for s in subs:
                try:
                    s.undeclare()
                except Exception:  # noqa: BLE001
                    pass
            session.close()
            self.server.stop()
        log.info("bridge: stopped; %d message(s) bridged", self.messages)
        return 0
