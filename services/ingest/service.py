"""The ingest adapter: port bytes → HubDecoder → IngestPipeline → lossless publishers.

What a tick completes is published as one ImuBundle per subject on ``mocap/<site>/<person>/imu/raw``
(docs/keys.md "Bundles"): one message for all of a subject's sensors instead of one per sensor, because
the bus costs about the same per tick for one message as for twelve (docs/benchmarks.md, "Live path").

Start-up stops with a message that says what to fix when the configuration is wrong (unknown part,
bad key chunk, unreadable calibration), when the port cannot be opened, or when the first frames
carry a node that is not configured. Running, an unplugged port is reopened with back-off (events
PORT_LOST / PORT_RESTORED), a node that falls silent is reported (SENSOR_LOST, the others go on).
"""

from __future__ import annotations

import logging
import time

from imocap.bus import keys
from imocap.bus.codec import Event
from imocap.bus.config import BusConfig
from imocap.bus.lossless import declare_lossless_publisher
from imocap.bus.service import DEGRADED, RUNNING, Service, StartupError
from imocap.core.hub.decoder import HubDecoder
from imocap.core.hub.protocol import HEADER_SIZE, RECORD_SIZE, Command, encode_command
from services.ingest.batches import Batches
from services.ingest.config import IngestConfig
from services.ingest.pipeline import IngestPipeline
from services.ingest.port import PortError, SerialPort, check_port_url

log = logging.getLogger("imocap.ingest")

#: Unknown nodes seen within this long after the first frame stop the start-up.
STARTUP_S = 1.0
#: Reads wait at most this long to be decoded (the reads of a batch are decoded together, see Ingest._loop).
DECODE_WAIT_NS = 5_000_000
#: Between reads, the loop sleeps until the next batch should be complete, at most this long and never long
#: enough for more than READ_PAUSE_MAX_BYTES to wait in the port's buffer (a read per hub frame cost a wake-up
#: per millisecond, ~20 % of ingest's CPU at 12 nodes).
READ_PAUSE_MAX_S = 0.004
READ_PAUSE_MAX_BYTES = 2048


def load_calibrations(cfg: IngestConfig):
    if not cfg.calibration:
        return {}
    from imocap.core.calibration.triad import CalibrationError, load_calibration

    try:
        cals = load_calibration(cfg.calibration)
    except CalibrationError as e:
        raise StartupError(f"ingest: {e}") from None
    sensors = {n.sensor for n in cfg.nodes.values()}
    unused = sorted(set(cals) - sensors)
    if unused:
        log.warning("ingest: calibration %s has sensors no node uses: %s", cfg.calibration, ", ".join(unused))
    missing = sorted(sensors - set(cals))
    if missing:
        log.warning("ingest: no stored calibration for %s (published uncalibrated)", ", ".join(missing))
    return cals


class Ingest:
    """One ingest process. ``run()`` returns when stopped (SIGTERM/SIGINT) or ``seconds`` have passed."""

    def __init__(self, cfg: IngestConfig, bus: BusConfig, *, instance: str | None = None) -> None:
        self.cfg = cfg
        self.bus = bus
        self.instance = instance
        self.pipeline = IngestPipeline(cfg, load_calibrations(cfg))
        self.decoder = HubDecoder(hub_id=cfg.hub_id)
        self.port = SerialPort(cfg.port, cfg.baudrate) if cfg.port else None
        self.svc: Service | None = None
        self._pubs: dict[str, object] = {}  # subject → its bundle publisher
        self._first_frame_mono: float | None = None
        self._warned_unknown: set[int] = set()
        self._lost = [False] * len(self.pipeline.nodes)
        self._last_frame_rx = 0
        self._next_check = 0.0
        self._unread: list[tuple[bytes, int]] = []  # reads not decoded yet: (bytes, receive time ns)
        self._unread_bytes = 0
        self._frame_bytes = 0  # size of the last decoded frames (0: none yet)
        self._frame_period_ns = 0  # hub time between the last decoded frames (0: not known yet)
        self.ble = None

    # --- start-up

    def _open_port_first_time(self) -> None:
        try:
            self.port.open()
        except PortError as e:
            raise StartupError(f"ingest: {e}") from None
        log.info("ingest: reading hub port %s", self.cfg.port)
        self._send_start()

    def _send_start(self) -> None:
        if self.cfg.send_start:
            try:
                self.port.write(encode_command(Command.START))
            except PortError as e:
                log.warning("ingest: could not send START to the hub (%s); reading anyway", e)

    def run(self, seconds: float | None = None) -> int:
        if self.port is not None:
            problem = check_port_url(self.cfg.port)
            if problem:
                raise StartupError(f"ingest: {problem}")
        with Service("ingest", bus=self.bus, instance=self.instance) as svc:
            self.svc = svc
            svc.info.update({"port": str(self.cfg.port), "subjects": ",".join(self.cfg.subjects)})
            if self.cfg.source_file:
                svc.info["config"] = self.cfg.source_file
            svc.status_hooks.append(self._status_hook)
            for subject in self.cfg.subjects:
                self._pubs[subject] = declare_lossless_publisher(svc.session, keys.imu_raw_bundle(subject))
            if self.cfg.ble:
                from services.ingest.ble_source import BleSource

                self.ble = BleSource(self.cfg.ble, svc.stop_event)
                self.ble.start()
            if self.port is not None:
                self._open_port_first_time()
            svc.info["port_state"] = "open"
            log.info(
                "ingest: publishing %d sensor(s) on %s",
                len(self.pipeline.nodes),
                ", ".join(keys.imu_raw_bundle(s) for s in self.cfg.subjects),
            )
            deadline = None if seconds is None else time.monotonic() + seconds
            try:
                self._loop(deadline)
            finally:
                self._decode()
                self._publish(self.pipeline.all_batches())
                if self.port is not None:
                    self.port.close()
                self._status_hook(svc)
        return 0

    # --- the loop

    def _loop(self, deadline: float | None) -> None:
        svc = self.svc
        while not svc.stopping and (deadline is None or time.monotonic() < deadline):
            if self.port is not None:
                try:
                    data = self.port.read(self.cfg.read_size, 0.01)
                except PortError as e:
                    self._port_lost(str(e))
                    if not self._reopen(deadline):
                        return
                    continue
                if data:
                    self._unread.append((data, time.time_ns()))
                    self._unread_bytes += len(data)
                if self._unread and self._decode_due():
                    self._decode()
                if data:
                    self._pause_for_batch()
            if self.ble is not None:
                fr = self.ble.drain(wait_s=0.01 if self.port is None else 0.0)
                if fr.n_frames:
                    self._handle(fr)
            now = time.time_ns()
            self._publish(self.pipeline.due_batches(now))
            if time.monotonic() >= self._next_check:
                self._next_check = time.monotonic() + 0.1
                self._check_nodes(now)

    def _decode_due(self) -> bool:
        """Whether to decode the reads kept so far. The hub writes a frame a millisecond and the port wakes for
        each, but a batch completes only every ``batch_samples`` frames: decoding every read cost ~40 array
        operations a read. So reads wait until they hold the frames that complete the next batch (by the size of
        the last frames), DECODE_WAIT_NS at most; the first reads are decoded at once (unknown nodes stop the
        start-up). Each frame keeps the receive time of the read that brought it (HubDecoder.feed_reads)."""
        wait_ns = min(DECODE_WAIT_NS, int(self.cfg.max_batch_latency_ms * 1e6))  # 0: decode every read
        if not self._frame_bytes or wait_ns == 0:
            return True
        need = self._frame_bytes * self.pipeline.records_to_next_batch() - self.decoder.buffered
        return self._unread_bytes >= need or time.time_ns() - self._unread[0][1] >= wait_ns

    def _pause_for_batch(self) -> None:
        """Sleep until the frames of the next batch should have arrived (READ_PAUSE_MAX_S at most, and no more
        than READ_PAUSE_MAX_BYTES of hub data left waiting in the port), so that a read brings several frames."""
        if not self._frame_bytes or not self._frame_period_ns:
            return
        waiting = self.decoder.buffered + self._unread_bytes
        frames = self.pipeline.records_to_next_batch() - waiting / self._frame_bytes
        cap = min(READ_PAUSE_MAX_S, READ_PAUSE_MAX_BYTES / self._frame_bytes * self._frame_period_ns * 1e-9)
        pause = min(cap, frames * self._frame_period_ns * 1e-9)
        if pause >= 5e-4:
            time.sleep(pause)

    def _decode(self) -> None:
        if not self._unread:
            return
        fr = self.decoder.feed_reads(self._unread)
        self._unread, self._unread_bytes = [], 0
        if fr.n_frames:
            self._frame_bytes = HEADER_SIZE + 2 + RECORD_SIZE * fr.n_records // fr.n_frames
        if fr.n_frames > 1:
            self._frame_period_ns = max(0, int(fr.t_ns[-1] - fr.t_ns[0]) // (fr.n_frames - 1))
        self._handle(fr)

    def _handle(self, fr) -> None:
        if fr.n_frames == 0:
            return
        self._last_frame_rx = int(fr.rx_ns[-1])
        if self._first_frame_mono is None:
            self._first_frame_mono = time.monotonic()
        batches = self.pipeline.batches(fr)
        new_unknown = self.pipeline.unknown_nodes - self._warned_unknown
        if new_unknown:
            self._unknown_nodes(sorted(new_unknown))
        self._publish(batches)

    def _unknown_nodes(self, ids: list[int]) -> None:
        known = sorted(self.cfg.nodes)
        where = self.cfg.source_file or "the ingest configuration"
        msg = (
            f"ingest: node {', '.join(map(str, ids))} in hub frames is not in {where} (known: "
            f'{", ".join(map(str, known))}); add it under "nodes" (or --nodes) or remove it from the hub'
        )
        if time.monotonic() - (self._first_frame_mono or 0) <= STARTUP_S:
            raise StartupError(msg)
        self._warned_unknown.update(ids)
        self.svc.error(msg + " (its records are dropped)")

    def _publish(self, batches: Batches) -> None:
        """Put ``batches`` (any subjects) as one ImuBundle per subject."""
        if not batches:
            return
        bundles = self.pipeline.writer.bundles(batches)
        for subject, payload in bundles:
            self._pubs[subject].put(payload)
        c = self.svc.counters
        c.inc("messages_published", len(bundles))
        c.inc("batches_published", len(batches))
        c.inc("samples_published", batches.n_samples)

    # --- port loss and node silence

    def _port_lost(self, why: str) -> None:
        svc = self.svc
        svc.error(f"ingest: {why}; reopening with back-off")
        svc.counters.inc("port_lost")
        svc.info["port_state"] = "lost"
        svc.set_state(DEGRADED)
        self._decode()  # what was read before the loss is the hub's data
        self._publish(self.pipeline.all_batches())
        self.port.close()
        self.decoder.reset_buffer()
        for s in self.cfg.subjects:
            svc.publish_event(s, Event.PORT_LOST, why, labels={"port": str(self.cfg.port)}, log_it=False)

    def _reopen(self, deadline: float | None) -> bool:
        svc = self.svc
        delay = self.cfg.reopen_initial_s
        t0 = time.monotonic()
        while not svc.stopping and (deadline is None or time.monotonic() < deadline):
            if svc.wait(delay):
                return False
            try:
                self.port.open()
            except PortError as e:
                svc.counters.inc("port_open_failures")
                log.debug("ingest: reopen failed: %s", e)
                delay = min(delay * 2, self.cfg.reopen_max_s)
                continue
            svc.counters.inc("port_reopens")
            svc.info["port_state"] = "open"
            svc.set_state(RUNNING)
            self._send_start()
            outage = time.monotonic() - t0
            for s in self.cfg.subjects:
                svc.publish_event(
                    s,
                    Event.PORT_RESTORED,
                    f"ingest: hub port {self.cfg.port} reopened after {outage:.1f} s",
                    values={"outage_s": outage},
                    labels={"port": str(self.cfg.port)},
                )
            return True
        return False

    def _check_nodes(self, now_ns: int) -> None:
        if self._first_frame_mono is None:
            return
        timeout_ns = int(self.cfg.node_timeout_s * 1e9)
        hub_alive = now_ns - self._last_frame_rx < timeout_ns
        if not hub_alive or time.monotonic() - self._first_frame_mono < self.cfg.node_timeout_s:
            return
        svc = self.svc
        for k, node in enumerate(self.pipeline.nodes):
            silent_ns = now_ns - int(self.pipeline.last_rx[k]) if self.pipeline.last_rx[k] else None
            silent = silent_ns is None or silent_ns > timeout_ns
            if silent and not self._lost[k]:
                self._lost[k] = True
                svc.counters.inc("sensors_lost")
                what = "sends nothing" if silent_ns is None else f"silent for {silent_ns / 1e9:.1f} s"
                svc.publish_event(
                    node.subject,
                    Event.SENSOR_LOST,
                    f"ingest: node {node.node_id} ({node.subject} {node.sensor}) {what}",
                    sensor=node.sensor,
                    values={"node_id": node.node_id},
                )
            elif not silent and self._lost[k]:
                self._lost[k] = False
                svc.counters.inc("sensors_recovered")
                svc.publish_event(
                    node.subject,
                    Event.SENSOR_RECOVERED,
                    f"ingest: node {node.node_id} ({node.subject} {node.sensor}) is back",
                    sensor=node.sensor,
                    values={"node_id": node.node_id},
                )
        if svc.info.get("port_state") == "open":
            svc.set_state(DEGRADED if any(self._lost) else RUNNING)
        svc.info["lost_sensors"] = ",".join(n.sensor for k, n in enumerate(self.pipeline.nodes) if self._lost[k])

    def _status_hook(self, svc: Service) -> None:
        stats = self.decoder.stats.as_dict()
        if self.ble is not None:
            for nid, d in self.ble.decoders.items():
                for k, v in vars(d.stats).items():
                    stats[f"ble.{nid}.{k}"] = v
        stats["unknown_records"] = self.pipeline.unknown_records
        for k, node in enumerate(self.pipeline.nodes):
            stats[f"node.{node.node_id}.samples"] = int(self.pipeline.samples_in[k])
        svc.counters.update(stats)
