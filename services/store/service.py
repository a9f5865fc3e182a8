"""The store adapter: every message on ``mocap/**`` into MCAP files, one per subject session, and history.

Subscribes the configured key expressions with the lossless subscriber (history from publishers'
caches, heartbeat recovery), stamps each message (log time = hub time, publish time = receive time)
and hands it to the subject's :class:`~imocap.core.store.mcap_file.McapFileWriter`. The writer loop
(main thread) flushes every open file each ``flush_s``: that is the bound on what a kill -9 loses,
and the publishers' caches give that back when the store comes back while they run (duplicates are
told apart by publisher and sequence number). At start, files left truncated are recovered.

A disk that refuses a write (full, unwritable folder) abandons that file (recovered later, never left
corrupt), keeps the messages in memory (``max_pending_mb``), says so on the status, and retries every
``retry_s``. The queryable ``mocap/<site>/<person>/history`` answers stored messages in time order.
"""

from __future__ import annotations

import errno
import fcntl
import logging
import os
import socket
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import imocap
from imocap.bus import keys
from imocap.bus.codec import DECODERS
from imocap.bus.config import BusConfig
from imocap.bus.lossless import declare_lossless_subscriber
from imocap.bus.service import DEGRADED, RUNNING, Service
from imocap.core.store import foxglove as fox
from imocap.core.store import layout
from imocap.core.store.erasure import tombstones
from imocap.core.store.foxglove import SkeletonEncoder
from imocap.core.store.mcap_file import McapFileWriter, StoredMessage, is_complete, recover, scan
from services.store.config import StoreConfig
from services.store.schemas import hub_time, schema_for

log = logging.getLogger("imocap.store")

TICK_S = 0.05
OTHER = layout.OTHER  # pseudo-subject of keys that name no subject (e.g. imocap/status/**)


@dataclass
class SubjectLog:
    """One subject's recording: the open file (if any), messages waiting for the disk, the clock offset."""

    name: str
    folder: Path
    writer: McapFileWriter | None = None
    session: str = ""
    part: int = 0
    opened_mono: float = 0.0
    last_rx_mono: float = 0.0
    pending: deque[StoredMessage] = field(default_factory=deque)
    pending_bytes: int = 0
    offset_ns: int | None = None  # hub time − receive time, from the last message that had hub time
    calibrations: set[str] = field(default_factory=set)
    broken: list[Path] = field(default_factory=list)  # abandoned files to recover when the disk allows
    sources: dict[str, tuple[str, int]] = field(default_factory=dict)  # on disk: last publisher/sn per topic
    skeleton: SkeletonEncoder | None = None
    skeleton_t: int = -(2**62)  # log time of the last skeleton frame written


class Store:
    """One store instance writing into ``cfg.dir``. ``run()`` returns when stopped or after ``seconds``."""

    def __init__(self, cfg: StoreConfig, bus: BusConfig, *, instance: str | None = None) -> None:
        self.cfg = cfg
        self.bus = bus
        self.instance = instance
        self.svc: Service | None = None
        self.subjects: dict[str, SubjectLog] = {}
        self._inbox: deque[StoredMessage] = deque()
        self._lock = threading.RLock()  # the writers: writer loop vs history queries
        self._restored: dict[str, tuple[str, int]] = {}  # topic → (source, sn) already on disk before this run
        #: (topic, source) → sequence numbers seen, while the subscription and the cache sweep overlap
        self._seen: dict[tuple[str, str], set[int]] | None = {}
        self._seen_until: float | None = None
        self._topics: dict[str, tuple[str, str | None]] = {}  # key → (subject, message name), parsed once
        self._to_sync: list[int] = []
        self._recovered = False  # the folder's truncated files were recovered (once, at start)
        self._sync_wanted = threading.Event()
        self._lockfile = None
        self._disk_ok = True
        self._next_retry = 0.0
        self._pending_total = 0

    # --- lifecycle

    def run(self, seconds: float | None = None) -> int:
        cfg = self.cfg
        with Service("store", bus=self.bus, instance=self.instance) as svc:
            self.svc = svc
            svc.info.update({"dir": str(cfg.dir), "keys": ",".join(cfg.keys), "flush_s": f"{cfg.flush_s:g}"})
            self._prepare_dir()
            subs = [
                declare_lossless_subscriber(svc.session, ke, self._on_sample, on_miss=self._on_miss) for ke in cfg.keys
            ]
            threading.Thread(target=self._sweep, name="store-sweep", daemon=True).start()
            threading.Thread(target=self._syncer, name="store-fsync", daemon=True).start()
            from services.store.erasure import StoreErasure
            from services.store.history import History

            history = History(self)
            erasure = StoreErasure(self)
            queryables = [svc.session.declare_queryable(ke, history.on_query) for ke in cfg.history_keys()]
            log.info(
                "store: recording %s into %s (flush every %g s%s)",
                ", ".join(cfg.keys),
                cfg.dir,
                cfg.flush_s,
                ", fsync" if cfg.fsync else "",
            )
            deadline = None if seconds is None else time.monotonic() + seconds
            next_flush = time.monotonic() + cfg.flush_s
            try:
                while not svc.stopping and (deadline is None or time.monotonic() < deadline):
                    svc.wait(TICK_S)
                    try:
                        self.drain()
                        now = time.monotonic()
                        if now >= next_flush:
                            self.flush_all()
                            self.housekeeping(now)
                            erasure.tick(now)
                            next_flush = now + cfg.flush_s
                    except Exception as e:  # noqa: BLE001 - one bad tick must not stop the archive
                        svc.error(f"store: a write tick failed ({type(e).__name__}: {e}); going on")
                        log.debug("tick failure", exc_info=True)
            finally:
                for ent in [*queryables, *(x for pair in subs for x in pair)]:
                    try:
                        ent.undeclare()
                    except Exception:  # noqa: BLE001 - best effort while stopping
                        pass
                self.drain()
                self.close_all()
                log.info(
                    "store: stopped; %d message(s) written, %d file(s) in %s",
                    svc.counters.get("messages_written"),
                    svc.counters.get("files_closed"),
                    cfg.dir,
                )
        return 0

    def _prepare_dir(self, *, recover_files: bool = True) -> bool:
        """Create the folder, take its lock and (at start only: later, files in it are open) recover truncated
        files and load what is on disk. False if the disk refuses (said on the status; retried)."""
        cfg, svc = self.cfg, self.svc
        try:
            cfg.dir.mkdir(parents=True, exist_ok=True)
            if self._lockfile is None:
                f = open(cfg.dir / ".store.lock", "a+")  # noqa: SIM115 - held for the life of the process
                try:
                    fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    f.close()
                    raise StoreBusy(
                        f"store: another store is writing into {cfg.dir} (its .store.lock is held); "
                        "give each store its own --dir"
                    ) from None
                self._lockfile = f
            if recover_files and not self._recovered:
                self._recover_all()
                self._recovered = True
        except OSError as e:
            self._disk_refused(f"cannot use the recordings folder {cfg.dir}", e)
            return False
        if not self._disk_ok:
            log.info("store: the recordings folder %s is writable again", cfg.dir)
        self._disk_ok = True
        svc.set_state(RUNNING)
        svc.info["disk"] = "ok"
        return True

    def _recover_all(self) -> None:
        svc = self.svc
        for path in layout.recordings(self.cfg.dir, include_active=True):
            if is_complete(path):
                continue
            t0 = time.monotonic()
            r = recover(path, library=_library(), fsync=self.cfg.fsync)
            svc.counters.inc("files_recovered")
            log.info(
                "store: recovered %s: %d message(s) kept, %d byte(s) of an unfinished chunk dropped (%.2f s)",
                path,
                r.messages,
                r.dropped_bytes,
                time.monotonic() - t0,
            )
        for leftover in self.cfg.dir.rglob("*.mcap.recovering"):
            leftover.unlink(missing_ok=True)
        self._restored.update(tombstones(self.cfg.dir))  # erased subjects' keys: not archived again from caches
        self._restored.update(layout.last_sources(self.cfg.dir))

    # --- receiving (subscriber thread): stamp and queue

    def _on_sample(self, sample) -> None:
        rx = time.time_ns()
        key = str(sample.key_expr)
        src, sn = "", 0
        si = sample.source_info
        if si is not None and si.source_id is not None:
            src, sn = f"{si.source_id.zid}/{si.source_id.eid}", int(si.source_sn or 0)
        self._inbox.append(StoredMessage(key, 0, rx, sample.payload.to_bytes(), src, sn))

    def _sweep(self) -> None:
        """Ask every publisher's cache for what it holds, once, shortly after the subscription starts.

        The advanced subscriber's own history query loses the race with live samples when many publishers
        run (measured: 16 publishers at 10 Hz, a late subscriber got half of the cached samples), so the
        store fills the gap itself; duplicates are told apart by publisher and sequence number.
        """
        import zenoh

        if self.svc.stop_event.wait(0.5):
            return
        n = 0
        for ke in self.cfg.keys:
            sel = f"{ke.rstrip('/')}/@adv/pub/**"
            try:
                replies = self.svc.session.get(
                    sel,
                    accept_replies=zenoh.ReplyKeyExpr.ANY,
                    consolidation=zenoh.ConsolidationMode.NONE,
                    target=zenoh.QueryTarget.ALL,
                    timeout=10.0,
                )
                for r in replies:
                    if r.ok is None:
                        continue
                    smp = r.ok
                    si = smp.source_info
                    if si is None or si.source_id is None:
                        continue
                    src = f"{si.source_id.zid}/{si.source_id.eid}"
                    m = StoredMessage(str(smp.key_expr), 0, time.time_ns(), smp.payload.to_bytes(), src, si.source_sn)
                    m.swept = True
                    self._inbox.append(m)
                    n += 1
            except Exception as e:  # noqa: BLE001 - the subscription still runs; say so and go on
                self.svc.error(f"store: asking the publishers' caches ({sel}) failed: {e}")
        self.svc.counters.inc("messages_swept", n)
        log.info("store: %d message(s) offered by the publishers' caches", n)
        self._seen_until = time.monotonic() + 10.0

    def _duplicate(self, m: StoredMessage) -> bool:
        """True for a message already stored: on disk before this run, or seen twice while subscription
        and cache sweep overlap (a window that closes 10 s after the sweep)."""
        seen = self._restored.get(m.topic)
        if seen is not None and seen[0] == m.source and m.sn <= seen[1]:
            return True
        if self._seen is None:
            return False
        if self._seen_until is not None and time.monotonic() > self._seen_until:
            self._seen = None  # the overlap is over: the subscription alone is contiguous
            return False
        got = self._seen.setdefault((m.topic, m.source), set())
        if m.sn in got:
            return True
        got.add(m.sn)
        return False

    def _on_miss(self, miss) -> None:
        self.svc.counters.inc("messages_missed", miss.nb)
        self.svc.error(f"store: {miss.nb} message(s) could not be recovered from their publisher ({miss.source})")

    # --- the writer loop (main thread)

    def drain(self) -> None:
        """Write everything received so far into its subject's file (or its pending queue)."""
        svc = self.svc
        n_in = n_written = n_bytes = n_dup = 0
        skeleton = self.cfg.skeleton_hz > 0
        with self._lock:
            now = time.monotonic()
            inbox = self._inbox
            try:
                while inbox:
                    m = inbox.popleft()
                    if m.source and self._duplicate(m):
                        n_dup += 1
                        continue
                    known = self._topics.get(m.topic)
                    if known is None:
                        known = self._topics[m.topic] = _topic_info(m.topic)
                    s = self.subjects.get(known[0]) or self._subject(known[0])
                    msg = self._stamp(s, m, known[1])
                    if msg is None:
                        continue
                    n_in += 1
                    s.last_rx_mono = now
                    if self._write(s, m):
                        n_written += 1
                        n_bytes += len(m.data)
                    if skeleton and known[1] == "PoseFrame":
                        self._skeleton(s, m, msg)
            finally:
                for name, n in (
                    ("messages_in", n_in),
                    ("messages_written", n_written),
                    ("bytes_in", n_bytes),
                    ("duplicates_dropped", n_dup),
                ):
                    if n:
                        svc.counters.inc(name, n)

    def _skeleton(self, s: SubjectLog, m: StoredMessage, pose) -> None:
        """The pose as foxglove.FrameTransforms on foxglove/<subject>/skeleton, at most skeleton_hz."""
        if m.log_time - s.skeleton_t < 1e9 / self.cfg.skeleton_hz and m.log_time >= s.skeleton_t:
            return
        if s.skeleton is None:
            s.skeleton = SkeletonEncoder(s.name)
        try:
            data = s.skeleton.encode(m.log_time, pose.joint_rotvec, pose.root_position or None)
        except (ValueError, IndexError):
            return  # a malformed pose has no skeleton; the PoseFrame itself is kept
        s.skeleton_t = m.log_time
        if self._write(s, StoredMessage(fox.topic(s.name), m.log_time, m.publish_time, data)):
            self.svc.counters.inc("skeleton_frames")

    def _subject(self, name: str) -> SubjectLog:
        s = self.subjects[name] = SubjectLog(name, layout.subject_dir(self.cfg.dir, name))
        s.sources = {k: v for k, v in self._restored.items() if _subject_of(k) == name}
        return s

    def _stamp(self, s: SubjectLog, m: StoredMessage, name: str | None):
        """Set the log time (hub time, else receive time mapped onto hub time); returns the decoded
        protobuf message, or None for a message to skip. ``name``: the key's message (None: not ours)."""
        if name is None:
            self.svc.counters.inc("messages_unknown_key")
            return None
        try:
            msg = DECODERS[name][1].FromString(m.data)
        except Exception as e:  # noqa: BLE001 - garbage is counted and kept out of the archive
            self.svc.counters.inc("messages_bad")
            self.svc.error(f"store: unreadable {name} on {m.topic} ({type(e).__name__}); not archived")
            return None
        t = hub_time(name, msg)
        if t is not None:
            s.offset_ns = t - m.publish_time
            m.log_time = t
        else:
            m.log_time = m.publish_time + (s.offset_ns or 0)
        if name == "SegmentFrames" and msg.calibration and msg.calibration not in s.calibrations:
            s.calibrations.add(msg.calibration)
            self._metadata(s, "imocap.calibration", {"id": msg.calibration, "first_log_time": str(m.log_time)})
        return msg

    def _metadata(self, s: SubjectLog, name: str, data: dict[str, str]) -> None:
        if s.writer is None:
            return
        try:
            s.writer.add_metadata(name, data)
        except OSError as e:
            self._writer_failed(s, e)

    def _write(self, s: SubjectLog, m: StoredMessage) -> bool:
        """Into the subject's file (True), or held in memory while the disk refuses (False)."""
        w = s.writer
        if w is not None and not s.pending and self._disk_ok:
            try:
                w.add(m)
                return True
            except OSError as e:
                self._writer_failed(s, e, also=m)
                return False
        if s.pending or not self._disk_ok or not self._open(s):
            self._hold(s, m)
            return False
        return self._write(s, m)

    def _hold(self, s: SubjectLog, m: StoredMessage) -> None:
        s.pending.append(m)
        s.pending_bytes += m.nbytes
        self._pending_total += m.nbytes
        while self._pending_total > self.cfg.max_pending_bytes and s.pending:
            old = s.pending.popleft()
            s.pending_bytes -= old.nbytes
            self._pending_total -= old.nbytes
            self.svc.counters.inc("messages_dropped")
            if self.svc.counters.get("messages_dropped") % 1000 == 1:
                self.svc.error(
                    f"store: the disk has refused writes for too long; {self.cfg.max_pending_bytes >> 20} MB held "
                    "in memory are full, the oldest messages are dropped (counted in messages_dropped)"
                )
        self.svc.counters.update({"messages_pending": sum(len(x.pending) for x in self.subjects.values())})

    def _open(self, s: SubjectLog) -> bool:
        """Open the subject's next file (a new session if none is running). False if the disk refuses."""
        now = datetime.now(UTC)
        if not s.session:
            s.session, s.part = now.strftime("%Y%m%dT%H%M%SZ"), 0
        path = layout.file_path(self.cfg.dir, s.name, s.session, s.part)
        try:
            s.folder.mkdir(parents=True, exist_ok=True)
            while path.exists():  # a restarted store in the same second, or a retry after a refused file
                s.part += 1
                path = layout.file_path(self.cfg.dir, s.name, s.session, s.part)
            w = McapFileWriter(
                path,
                schema_for,
                chunk_size=self.cfg.chunk_bytes,
                fsync=self.cfg.fsync,
                library=_library(),
                sources=s.sources,
            )
            w.add_metadata(
                "imocap",
                {
                    "subject": "" if s.name == OTHER else s.name,
                    "session": s.session,
                    "part": str(s.part),
                    "software": f"imocap {imocap.__version__}",
                    "store_instance": self.svc.instance,
                    "host": socket.gethostname(),
                    "keys": ",".join(self.cfg.keys),
                    "started_utc": now.isoformat(),
                    "log_time": "hub time (sensor clock, ns) where the message has one, else receive time + the "
                    "subject's last hub−receive offset",
                    "publish_time": "receive time (Unix epoch, ns)",
                },
            )
            w.add_metadata(
                "imocap.config",
                {
                    "flush_s": f"{self.cfg.flush_s:g}",
                    "fsync": str(self.cfg.fsync).lower(),
                    "max_file_mb": f"{self.cfg.max_file_bytes / 2**20:g}",
                    "max_file_s": f"{self.cfg.max_file_s:g}",
                    "session_gap_s": f"{self.cfg.session_gap_s:g}",
                },
            )
            for cal in sorted(s.calibrations):
                w.add_metadata("imocap.calibration", {"id": cal})
        except OSError as e:
            if "w" in locals():
                w.abandon()
                s.broken.append(path)
            self._disk_refused(f"cannot create {path}", e)
            return False
        s.writer, s.opened_mono = w, time.monotonic()
        self.svc.counters.inc("files_opened")
        log.info("store: %s: writing %s", s.name, path)
        return True

    def _writer_failed(self, s: SubjectLog, e: OSError, also: StoredMessage | None = None) -> None:
        w = s.writer
        s.writer = None
        back = list(w.unflushed) if w is not None else []
        if w is not None:
            w.abandon()
            s.broken.append(w.path)
        s.part += 1
        for m in [*back, *([also] if also is not None else [])]:
            self._hold(s, m)
        self.svc.counters.inc("messages_written", -len(back))
        self._disk_refused(f"writing {w.path if w else s.folder} failed", e)

    def _disk_refused(self, what: str, e: OSError) -> None:
        why = os.strerror(e.errno) if e.errno else str(e)
        hint = {
            errno.ENOSPC: "free some space",
            errno.EDQUOT: "raise the quota or free some space",
            errno.EACCES: "give the store write permission",
            errno.EROFS: "mount it read-write",
            errno.ENOTDIR: "a file is in the way of the folder",
            errno.EEXIST: "a file is in the way of the folder",
            errno.EFBIG: "the file size limit (ulimit -f) is reached; lower max_file_mb or raise the limit",
        }.get(e.errno or 0, "check the disk")
        self.svc.counters.inc("write_errors")
        if self._disk_ok:
            self.svc.error(
                f"store: {what}: {why} ({hint}); messages are kept in memory (up to "
                f"{self.cfg.max_pending_bytes >> 20} MB) and writing resumes when the disk allows, retried every "
                f"{self.cfg.retry_s:g} s"
            )
        self._disk_ok = False
        self._next_retry = time.monotonic() + self.cfg.retry_s
        self.svc.set_state(DEGRADED)
        self.svc.info["disk"] = f"refused: {why}"

    def flush_all(self) -> None:
        """Hand every open file's data to the OS (the kill -9 bound); the disk sync is the syncer's."""
        with self._lock:
            for s in list(self.subjects.values()):
                if s.writer is not None:
                    try:
                        s.writer.flush(fsync=False)
                    except OSError as e:
                        self._writer_failed(s, e)
            if self.cfg.fsync:
                self._to_sync = [s.writer.fileno() for s in self.subjects.values() if s.writer is not None]
                self._sync_wanted.set()

    def _syncer(self) -> None:
        """fsync the open files after each flush, off the writer loop (fsync of 50 files every 0.5 s in the
        loop halved the rate it kept up with, measured by 'imocap bench store'). A file closed meanwhile
        was synced by its close; a sync that fails is said on the status."""
        while not self.svc.stop_event.is_set():
            if not self._sync_wanted.wait(0.5):
                continue
            self._sync_wanted.clear()
            for fd in list(self._to_sync):
                try:
                    os.fsync(fd)
                except OSError as e:
                    if e.errno != errno.EBADF:
                        self.svc.counters.inc("fsync_errors")
                        self.svc.error(f"store: fsync failed ({os.strerror(e.errno or 0)}); a power loss may cost more")

    def flush_subject(self, name: str) -> tuple[Path | None, int, dict]:
        """Flush one subject's open file (for a history query): its path, size and channels, or (None, 0, {})."""
        with self._lock:
            self.drain()
            s = self.subjects.get(name)
            if s is None or s.writer is None:
                return None, 0, {}
            try:
                s.writer.flush(fsync=False)
            except OSError as e:
                self._writer_failed(s, e)
                return None, 0, {}
            return s.writer.path, s.writer.bytes_on_disk, s.writer.channels()

    def pending_of(self, name: str) -> list[StoredMessage]:
        with self._lock:
            s = self.subjects.get(name)
            return list(s.pending) if s is not None else []

    def housekeeping(self, now: float) -> None:
        """Rotate files past their size or duration, end idle sessions, retry a refused disk."""
        cfg = self.cfg
        with self._lock:
            if not self._disk_ok and now >= self._next_retry:
                self._retry()
            for s in list(self.subjects.values()):
                w = s.writer
                if w is None:
                    continue
                if now - s.last_rx_mono > cfg.session_gap_s:
                    self._close(s, "session ended (idle)")
                    s.session = ""
                elif w.bytes_on_disk >= cfg.max_file_bytes or now - s.opened_mono >= cfg.max_file_s:
                    self._close(s, "rotated")
                    s.part += 1

    def _retry(self) -> None:
        if not self._prepare_dir(recover_files=not self._recovered):
            return
        for s in self.subjects.values():
            for path in list(s.broken):
                try:
                    if path.exists() and not is_complete(path):
                        recover(path, library=_library(), fsync=self.cfg.fsync)
                        self.svc.counters.inc("files_recovered")
                    self._drop_held_on_disk(s, path)
                    s.broken.remove(path)
                except OSError as e:
                    self._disk_refused(f"recovering {path} failed", e)
                    return
            while s.pending:
                if s.writer is None and not self._open(s):
                    return
                m = s.pending.popleft()
                s.pending_bytes -= m.nbytes
                self._pending_total -= m.nbytes
                try:
                    s.writer.add(m)
                except OSError as e:
                    self._writer_failed(s, e, also=m)
                    return
                self.svc.counters.inc("messages_written")
                self.svc.counters.inc("bytes_in", len(m.data))
        self.svc.counters.update({"messages_pending": 0})
        log.info("store: writing again; every message held in memory is on disk")

    def _drop_held_on_disk(self, s: SubjectLog, path: Path) -> None:
        """Forget held messages that the refused file holds after all (a chunk can reach the disk before the
        write that failed): a message is its key and receive time."""
        if not s.pending or not path.exists():
            return
        present: set[tuple[str, int]] = set()
        scan(path, lambda ch, m: present.add((ch.topic, m.publish_time)))
        keep = deque()
        for m in s.pending:
            if (m.topic, m.publish_time) in present:
                s.pending_bytes -= m.nbytes
                self._pending_total -= m.nbytes
                self.svc.counters.inc("duplicates_dropped")
            else:
                keep.append(m)
        s.pending = keep

    def _close(self, s: SubjectLog, why: str) -> None:
        w = s.writer
        s.writer = None
        try:
            w.finish({"imocap.end": {"reason": why, "ended_utc": datetime.now(UTC).isoformat()}})
        except OSError as e:
            s.writer = w
            self._writer_failed(s, e)
            return
        s.sources = dict(w.persisted_sources)
        self.svc.counters.inc("files_closed")
        log.info("store: %s: %s closed (%s, %d message(s))", s.name, w.path.name, why, w.message_count)

    def close_all(self) -> None:
        with self._lock:
            for s in list(self.subjects.values()):
                if s.writer is not None:
                    self._close(s, "store stopped")
            if any(s.pending for s in self.subjects.values()):
                self._retry()  # one last try for what the disk refused
                for s in self.subjects.values():
                    if s.writer is not None:
                        self._close(s, "store stopped")
            left = sum(len(s.pending) for s in self.subjects.values())
            if left:
                self.svc.error(f"store: stopping with {left} message(s) the disk refused; they are lost")


class StoreBusy(RuntimeError):
    """Another store holds the recordings folder."""


def _library() -> str:
    return f"imocap {imocap.__version__} store"


def _topic_info(topic: str) -> tuple[str, str | None]:
    """(subject or OTHER, protobuf message name or None) of a bus key; the store keeps these per key."""
    p = keys.parse(topic)
    name = keys.KIND[p.kind].message if p is not None else None
    return (p.subject if p is not None and p.subject else OTHER), name


def _subject_of(topic: str) -> str:
    p = keys.parse(topic)
    return p.subject if p is not None and p.subject else OTHER
