"""BLE nodes through bleak (optional extra ``ble``): each node's notifications → a queue of packets.

One asyncio loop in a background thread connects to every configured node, subscribes to its
notify characteristic and puts ``(node_id, packet, rx_ns)`` on a queue; a lost connection is
retried with back-off. The ingest loop drains the queue and decodes with
:class:`imocap.core.hub.ble.BleNodeDecoder`, so BLE nodes reach the same pipeline as hub nodes.
"""

from __future__ import annotations

import asyncio
import logging
import queue
import threading
import time

import numpy as np

from imocap.core.hub.ble import NOTIFY_CHARACTERISTIC, BleNodeDecoder, BleSamples
from imocap.core.hub.decoder import DecodedFrames
from services.ingest.config import BleNode

log = logging.getLogger("imocap.ingest")


class BleSource:
    def __init__(self, nodes: tuple[BleNode, ...], stop: threading.Event, characteristic: str = NOTIFY_CHARACTERISTIC):
        self.nodes = nodes
        self.stop = stop
        self.characteristic = characteristic
        self.packets: queue.Queue = queue.Queue()
        self.decoders = {n.node_id: BleNodeDecoder(n.node_id) for n in nodes}
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        try:
            import bleak  # noqa: F401
        except ImportError:
            from imocap.bus.config import ConfigError

            raise ConfigError(
                "ingest: BLE nodes are configured but bleak is not installed; pip install 'imocap[ble]'"
            ) from None
        self._thread = threading.Thread(target=lambda: asyncio.run(self._main()), name="ingest-ble", daemon=True)
        self._thread.start()

    async def _main(self) -> None:
        await asyncio.gather(*(self._node(n) for n in self.nodes))

    async def _node(self, node: BleNode) -> None:
        from bleak import BleakClient

        delay = 0.5
        while not self.stop.is_set():
            try:
                async with BleakClient(node.address) as client:
                    log.info("ingest: BLE node %d (%s) connected", node.node_id, node.address)
                    delay = 0.5

                    def on_notify(_char, data: bytearray, nid=node.node_id) -> None:
                        self.packets.put((nid, bytes(data), time.time_ns()))

                    await client.start_notify(self.characteristic, on_notify)
                    while client.is_connected and not self.stop.is_set():
                        await asyncio.sleep(0.1)
            except Exception as e:  # noqa: BLE001 - any BLE failure: retry
                log.warning("ingest: BLE node %d (%s): %s; retrying in %.1f s", node.node_id, node.address, e, delay)
            await asyncio.sleep(delay)
            delay = min(delay * 2, 5.0)

    def drain(self, wait_s: float = 0.0) -> DecodedFrames:
        """Decode every queued packet into one DecodedFrames (one frame per sample)."""
        parts: list[DecodedFrames] = []
        try:
            item = self.packets.get(timeout=wait_s) if wait_s > 0 else self.packets.get_nowait()
        except queue.Empty:
            return DecodedFrames()
        while item is not None:
            nid, packet, rx = item
            parts.append(samples_to_frames(self.decoders[nid].feed(packet, rx), rx))
            try:
                item = self.packets.get_nowait()
            except queue.Empty:
                item = None
        return DecodedFrames.concat(parts)


def samples_to_frames(s: BleSamples, rx_ns: int) -> DecodedFrames:
    """BLE samples of one node as DecodedFrames (each sample is a frame with one record)."""
    T = s.t_ns.shape[0]
    return DecodedFrames(
        hub_id=np.zeros(T, np.uint8),
        seq=s.seq,
        t_ns=s.t_ns,
        rx_ns=np.full(T, rx_ns, np.int64),
        frame=np.arange(T),
        node_id=np.full(T, s.node_id, np.uint8),
        status=s.status,
        acc=s.acc,
        gyr=s.gyr,
        mag=s.mag,
        temp=s.temp,
    )
