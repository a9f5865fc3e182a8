"""The live Foxglove bridge: a Foxglove WebSocket client sees our keys as channels with their protobuf
schemas, and the messages it subscribes to are the bus payloads (a stdlib client; skipped without foxglove-sdk)."""

from __future__ import annotations

import base64
import json
import os
import select
import socket
import struct
import sys
import time

import pytest
from conftest import Proc, free_port

pytest.importorskip("foxglove")
pytestmark = pytest.mark.integration


class WsClient:
    """Just enough of RFC 6455 for the Foxglove WebSocket protocol: text and binary frames."""

    def __init__(self, port: int, timeout: float = 10.0) -> None:
        deadline = time.monotonic() + timeout
        while True:
            try:
                self.sock = socket.create_connection(("127.0.0.1", port), timeout=timeout)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(
            (
                f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
                "Sec-WebSocket-Protocol: foxglove.sdk.v1, foxglove.websocket.v1\r\n\r\n"
            ).encode()
        )
        head = b""
        while b"\r\n\r\n" not in head:
            head += self.sock.recv(1)
        assert b" 101 " in head.split(b"\r\n")[0], head
        self.buf = b""

    def _read(self, n: int) -> bytes:
        while len(self.buf) < n:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise ConnectionError("closed")
            self.buf += chunk
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def ready(self, wait: float) -> bool:
        """Whether a frame's first bytes are here or arrive within ``wait`` seconds."""
        return bool(self.buf) or bool(select.select([self.sock], [], [], wait)[0])

    def recv(self) -> tuple[int, bytes]:
        b0, b1 = self._read(2)
        n = b1 & 0x7F
        if n == 126:
            n = struct.unpack(">H", self._read(2))[0]
        elif n == 127:
            n = struct.unpack(">Q", self._read(8))[0]
        return b0 & 0x0F, self._read(n)

    def send_text(self, text: str) -> None:
        data, mask = text.encode(), os.urandom(4)
        n = len(data)
        head = bytes([0x81]) + (bytes([0x80 | n]) if n < 126 else bytes([0x80 | 126]) + struct.pack(">H", n))
        self.sock.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))


def test_foxglove_client_sees_channels_with_schemas_and_gets_the_payloads(router, processes, tmp_path):
    from imocap.bus.codec import PoseFrame

    port = free_port()
    br = processes.start("bridge", "store", "bridge", "--router", router.endpoint, "--port", str(port))
    br.wait_for("bridge: serving", timeout=30)
    argv = [sys.executable, "-m", "imocap.bench.store_load", "--router", router.endpoint, "--subjects", "clinic/p09"]
    load = Proc("store-load", argv + ["--seconds", "6"])
    processes.started.append(load)
    ws = WsClient(port)
    channels: dict[str, dict] = {}
    sub_id = 7
    got = []
    deadline = time.monotonic() + 20
    subscribed_at = None

    def subscribe() -> float:
        pose = channels["mocap/clinic/p09/pose"]
        ws.send_text(json.dumps({"op": "subscribe", "subscriptions": [{"id": sub_id, "channelId": pose["id"]}]}))
        return time.monotonic()

    while time.monotonic() < deadline and len(got) < 5:
        if not ws.ready(0.5):
            # the SDK may refuse a subscription to a channel it has just advertised ("unknown channel", seen once
            # in CI): ask again, with the same id (a repeat of a subscription that held is refused harmlessly)
            if subscribed_at is not None and not got and time.monotonic() - subscribed_at > 2.0:
                subscribed_at = subscribe()
            continue
        op, data = ws.recv()
        if op == 1:
            msg = json.loads(data)
            if msg.get("op") == "advertise":
                for ch in msg["channels"]:
                    channels[ch["topic"]] = ch
                if "mocap/clinic/p09/pose" in channels and subscribed_at is None:
                    subscribed_at = subscribe()
        elif op == 2 and data[0] == 1:  # message data: opcode, subscription id, log time, payload
            sid, _ = struct.unpack("<IQ", data[1:13])
            assert sid == sub_id
            got.append(PoseFrame.FromString(data[13:]))
    assert load.wait(30) == 0
    pose = channels["mocap/clinic/p09/pose"]
    assert pose["schemaName"] == "imocap.v1.PoseFrame" and pose["encoding"] == "protobuf"
    assert channels["foxglove/clinic/p09/skeleton"]["schemaName"] == "foxglove.FrameTransforms"
    assert len(got) >= 5 and all(p.subject == "clinic/p09" and len(p.joint_rotvec) == 72 for p in got)
