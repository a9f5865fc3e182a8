"""One MCAP recording file: a writer whose loss on a crash is bounded, a tolerant reader, and recovery.

Writing (:class:`McapFileWriter`): one channel per topic (the bus key), protobuf schemas embedded,
zstd chunks, full index and summary at :meth:`McapFileWriter.finish`. :meth:`McapFileWriter.flush`
closes the chunk being built and hands it to the OS (and, with ``fsync``, to the disk), so a kill -9
loses only what arrived since the last flush; the caller flushes every ``flush_s`` (the store: 0.5 s).

A file that was being written when its writer died has no summary and may end inside a record. Its
complete chunks still read: :func:`scan` reads records until the first one that does not, and
:func:`recover` rewrites what reads into a valid file (to a temporary name, then an atomic rename, so
the original is never damaged and a crash during recovery leaves it to be recovered again).

Restart bookkeeping: each message's ``sequence`` holds the low 32 bits of its publisher's sequence
number, and metadata records name the publisher of each topic ("imocap.source" when it changes,
"imocap.sources" with every topic's last publisher and sequence at the start and end of a file), so a
restarted store can tell which of the messages that publishers' caches offer again it already holds.
"""

from __future__ import annotations

import io
import json
import os
import struct
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from mcap._chunk_builder import ChunkBuilder
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, MessageIndex, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

MAGIC = b"\x89MCAP0\r\n"
PROFILE = "imocap"
SOURCE_RECORD = "imocap.source"  # {"topic": key, "source": "<zid>/<eid>"}: the topic's publisher changed
SOURCES_RECORD = "imocap.sources"  # {key: "<source> <sn>"}: every topic's last publisher and sequence


class StoreFileError(OSError):
    """A recording file cannot be written or read; the message names the file and the cause."""


@dataclass(frozen=True)
class SchemaSpec:
    """A message schema to embed: ``name`` (e.g. imocap.v1.ImuBatch), ``encoding`` and its ``data``."""

    name: str
    data: bytes
    encoding: str = "protobuf"
    message_encoding: str = "protobuf"


@dataclass
class StoredMessage:
    """One message as stored: ``log_time``/``publish_time`` in ns, ``data`` the serialized payload.

    ``source`` ("<zid>/<eid>", "" when unknown) and ``sn`` (the publisher's sequence number) serve the
    duplicate check of a restarted store; ``sequence`` in the file is ``sn`` modulo 2³².
    """

    topic: str
    log_time: int
    publish_time: int
    data: bytes
    source: str = ""
    sn: int = 0
    swept: bool = False  # came from a query of the publishers' caches, not from the subscription

    @property
    def nbytes(self) -> int:
        return len(self.data) + len(self.topic) + 32


def encode_sources(sources: dict[str, tuple[str, int]]) -> dict[str, str]:
    return {k: f"{src} {sn}" for k, (src, sn) in sources.items()}


def decode_sources(data: dict[str, str]) -> dict[str, tuple[str, int]]:
    out: dict[str, tuple[str, int]] = {}
    for k, v in data.items():
        src, _, sn = v.rpartition(" ")
        try:
            out[k] = (src, int(sn))
        except ValueError:
            continue
    return out


_MESSAGE_HEADER = struct.Struct("<BQHIQQ")  # opcode, record length, channel id, sequence, log time, publish time


class _FastChunkBuilder(ChunkBuilder):
    """mcap's ChunkBuilder with a message record packed in one struct call; the bytes are the same
    (tests/core/store/test_mcap_file.py reads them back with the mcap library)."""

    def add(self, ch: int, seq: int, lt: int, pt: int, data: bytes) -> None:
        if self.num_messages == 0 or lt < self.message_start_time:
            self.message_start_time = lt
        if lt > self.message_end_time:
            self.message_end_time = lt
        idx = self.message_indices.get(ch)
        if idx is None:
            idx = self.message_indices[ch] = MessageIndex(channel_id=ch, records=[])
        buf = self.record_writer._buffer  # noqa: SLF001 - mcap 1.6.0's RecordBuilder (pinned)
        idx.records.append((lt, buf.tell()))
        self.num_messages += 1
        buf.write(_MESSAGE_HEADER.pack(5, 22 + len(data), ch, seq, lt, pt))
        buf.write(data)

    def add_message(self, message: Message) -> None:
        lt = message.log_time
        if self.num_messages == 0:
            self.message_start_time = lt
        elif lt < self.message_start_time:
            self.message_start_time = lt
        if lt > self.message_end_time:
            self.message_end_time = lt
        idx = self.message_indices.get(message.channel_id)
        if idx is None:
            idx = self.message_indices[message.channel_id] = MessageIndex(channel_id=message.channel_id, records=[])
        buf = self.record_writer._buffer  # noqa: SLF001 - mcap 1.6.0's RecordBuilder (pinned)
        idx.records.append((lt, buf.tell()))
        self.num_messages += 1
        data = message.data
        buf.write(
            _MESSAGE_HEADER.pack(5, 22 + len(data), message.channel_id, message.sequence, lt, message.publish_time)
        )
        buf.write(data)


class McapFileWriter:
    """Writes one MCAP file. Not thread-safe: one thread writes (the store's writer loop).

    path: the file to create (it must not exist); schema_for(topic) → SchemaSpec, or None to refuse the
    topic (ValueError); chunk_size: bytes of uncompressed messages that close a chunk early; fsync: also
    fsync at each flush (survives power loss, not only a crash); opener: how the file is opened (tests
    give one whose disk fills up). Any OSError from the file propagates
    and leaves the writer ``broken``: the caller keeps its :attr:`unflushed` messages, and the file on
    disk is recovered by :func:`recover`.
    """

    def __init__(
        self,
        path: str | Path,
        schema_for: Callable[[str], SchemaSpec | None],
        *,
        chunk_size: int = 4 * 1024 * 1024,
        compression: str = "zstd",
        fsync: bool = True,
        library: str = "imocap",
        sources: dict[str, tuple[str, int]] | None = None,
        opener: Callable = open,
    ) -> None:
        self.path = Path(path)
        self._schema_for = schema_for
        self._fsync = fsync
        self.broken = False
        self.finished = False
        self.message_count = 0
        self.start_time: int | None = None
        self.end_time: int | None = None
        self.unflushed: list[StoredMessage] = []  # messages since the last successful flush
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._file_sources: dict[str, str] = {}
        #: every topic's last publisher and sequence number that is on disk (from earlier files too)
        self.persisted_sources: dict[str, tuple[str, int]] = dict(sources or {})
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[compression]
        self._f = opener(self.path, "xb")  # closed in finish()/abandon()
        try:
            self._w = Writer(self._f, chunk_size=chunk_size, compression=comp)
            self._cb = self._w._Writer__chunk_builder = _FastChunkBuilder()  # noqa: SLF001 - see _FastChunkBuilder
            self._stats = self._w._Writer__statistics  # noqa: SLF001 - updated by add() as add_message would
            self._chunk_size = chunk_size
            self._w.start(profile=PROFILE, library=library)
            if self.persisted_sources:
                self._w.add_metadata(SOURCES_RECORD, encode_sources(self.persisted_sources))
        except BaseException:
            self.abandon()
            raise

    def fileno(self) -> int:
        return self._f.fileno()

    def channels(self) -> dict[int, Channel]:
        """The file's channels by id (for reading the open file, see :func:`scan`)."""
        return {cid: Channel(cid, topic, "", 0, {}) for topic, cid in self._channels.items()}

    @property
    def bytes_on_disk(self) -> int:
        try:
            return self._f.tell()
        except (OSError, ValueError):
            return 0

    def add(self, m: StoredMessage) -> None:
        """Add a message to the chunk being built (written when it is full or at the next flush).

        The fast path of mcap's Writer.add_message (same statistics, same records): a few µs a message.
        """
        if self.broken or self.finished:
            self._guard()
        topic = m.topic
        ch = self._channels.get(topic)
        t = m.log_time if m.log_time > 0 else 0
        try:
            if ch is None:
                ch = self._channel(topic)
            if m.source and self._file_sources.get(topic) != m.source:
                self._finalize_chunk()  # the record must come after the previous publisher's messages
                self._w.add_metadata(SOURCE_RECORD, {"topic": topic, "source": m.source})
                self._file_sources[topic] = m.source
            st = self._stats
            if st.message_count == 0 or t < st.message_start_time:
                st.message_start_time = t
            if t > st.message_end_time:
                st.message_end_time = t
            st.channel_message_counts[ch] += 1
            st.message_count += 1
            cb = self._cb
            cb.add(ch, m.sn & 0xFFFFFFFF, t, m.publish_time if m.publish_time > 0 else 0, m.data)
            if cb.record_writer._buffer.tell() > self._chunk_size:  # noqa: SLF001
                self._finalize_chunk()
        except OSError:
            self.broken = True
            raise
        self.unflushed.append(m)
        self.message_count += 1
        if self.start_time is None or t < self.start_time:
            self.start_time = t
        if self.end_time is None or t > self.end_time:
            self.end_time = t

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._guard()
        try:
            self._w.add_metadata(name, {str(k): str(v) for k, v in data.items()})
        except OSError:
            self.broken = True
            raise

    def flush(self, fsync: bool | None = None) -> None:
        """Write the chunk being built and hand the bytes to the OS (and to the disk with ``fsync``; None:
        the writer's setting). A caller may fsync :meth:`fileno` from another thread instead."""
        self._guard()
        try:
            self._finalize_chunk()
            self._f.flush()
            if self._fsync if fsync is None else fsync:
                os.fsync(self._f.fileno())
        except OSError:
            self.broken = True
            raise
        for m in self.unflushed:
            if m.source:
                self.persisted_sources[m.topic] = (m.source, m.sn)
        self.unflushed.clear()

    def finish(self, metadata: dict[str, dict[str, str]] | None = None) -> None:
        """Flush, write the closing metadata records, the index and summary and close the file."""
        self.flush()
        try:
            for name, data in (metadata or {}).items():
                self._w.add_metadata(name, {str(k): str(v) for k, v in data.items()})
            self._w.add_metadata(SOURCES_RECORD, encode_sources(self.persisted_sources))
            self._w.finish()
            self._f.flush()
            if self._fsync:
                os.fsync(self._f.fileno())
            self._f.close()
        except OSError:
            self.broken = True
            raise
        self.finished = True

    def abandon(self) -> None:
        """Close the file without a summary (after a write error); :func:`recover` makes it valid later."""
        self.broken = True
        try:
            self._f.close()
        except OSError:
            pass

    def _guard(self) -> None:
        if self.broken or self.finished:
            raise StoreFileError(f"{self.path}: the writer is {'broken' if self.broken else 'finished'}")

    def _channel(self, topic: str) -> int:
        spec = self._schema_for(topic)
        if spec is None:
            raise ValueError(f"no schema for topic {topic!r}")
        sid = self._schemas.get(spec.name)
        if sid is None:
            sid = self._schemas[spec.name] = self._w.register_schema(spec.name, spec.encoding, spec.data)
        ch = self._channels[topic] = self._w.register_channel(topic, spec.message_encoding, sid)
        return ch

    def _finalize_chunk(self) -> None:
        # mcap 1.6.0 has no public "close the chunk now"; pinned in pyproject.toml.
        self._w._Writer__finalize_chunk()  # noqa: SLF001


# --- reading


@dataclass
class ScanResult:
    """What :func:`scan` found: the records that read, and whether the file was complete."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: list[Metadata] = field(default_factory=list)
    message_count: int = 0
    complete: bool = False  # a footer was read
    error: str = ""  # why reading stopped early ("" when complete)
    valid_bytes: int = 0  # length of the prefix that reads
    sources: dict[str, tuple[str, int]] = field(default_factory=dict)  # last publisher/sequence per topic


class _CountingReader:
    """A file wrapper that tells how far the reader got and reads no further than ``limit`` bytes."""

    def __init__(self, f, limit: int | None = None) -> None:
        self._f = f
        self.pos = 0
        self._limit = limit

    def read(self, n: int = -1) -> bytes:
        if self._limit is not None:
            left = self._limit - self.pos
            n = left if n < 0 else min(n, left)
        b = self._f.read(n)
        self.pos += len(b)
        return b

    def readable(self) -> bool:
        return True


def scan(
    path: str | Path,
    on_message: Callable[[Channel, Message], None] | None = None,
    *,
    on_metadata: Callable[[Metadata], None] | None = None,
    limit_bytes: int | None = None,
    channels: dict[int, Channel] | None = None,
    chunk_wanted: Callable[[int, int], bool] | None = None,
) -> ScanResult:
    """Read ``path`` from the start, record by record, until its end or the first record that does not read.

    on_message(channel, message) and on_metadata(record) are called in file order; limit_bytes: read no
    further than this (a file still being written). With ``channels`` (the file's channels by id, known to
    its writer), ``chunk_wanted(start, end)`` may skip chunks by their log-time range without decompressing
    them. Never raises for a damaged file: :attr:`ScanResult.error` says what stopped it,
    :attr:`ScanResult.valid_bytes` where.
    """
    res = ScanResult()
    if channels:
        res.channels.update(channels)
    skip = chunk_wanted if channels else None
    file_sources: dict[str, str] = {}
    with open(path, "rb") as raw:
        f = _CountingReader(raw, limit_bytes)
        reader = StreamReader(f, skip_magic=False, emit_chunks=True, validate_crcs=True)
        try:
            for rec in reader.records:
                if isinstance(rec, Chunk):
                    if skip is not None and not skip(rec.message_start_time, rec.message_end_time):
                        res.valid_bytes = f.pos
                        continue
                    for inner in breakup_chunk(rec, validate_crc=True):
                        _note(inner, res, file_sources, on_message, on_metadata)
                else:
                    _note(rec, res, file_sources, on_message, on_metadata)
                res.valid_bytes = f.pos
            res.complete = True
        except Exception as e:  # noqa: BLE001 - a damaged or truncated file ends the scan, whatever the cause
            res.error = f"{type(e).__name__}: {e}" if str(e) else type(e).__name__
    return res


def _note(rec, res: ScanResult, file_sources: dict[str, str], on_message, on_metadata) -> None:
    if isinstance(rec, Schema):
        res.schemas[rec.id] = rec
    elif isinstance(rec, Channel):
        res.channels[rec.id] = rec
    elif isinstance(rec, Metadata):
        res.metadata.append(rec)
        if rec.name == SOURCES_RECORD:
            res.sources.update(decode_sources(rec.metadata))
        elif rec.name == SOURCE_RECORD:
            file_sources[rec.metadata.get("topic", "")] = rec.metadata.get("source", "")
        if on_metadata is not None:
            on_metadata(rec)
    elif isinstance(rec, Message):
        res.message_count += 1
        ch = res.channels.get(rec.channel_id)
        if ch is None:
            return
        src = file_sources.get(ch.topic)
        if src:
            prev = res.sources.get(ch.topic)
            high = prev[1] & ~0xFFFFFFFF if prev and prev[0] == src else 0
            res.sources[ch.topic] = (src, high | rec.sequence)
        if on_message is not None:
            on_message(ch, rec)


def is_complete(path: str | Path) -> bool:
    """True if ``path`` ends with an MCAP footer and magic and its summary reads."""
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            if f.tell() < 2 * len(MAGIC) + 8:
                return False
            f.seek(-len(MAGIC), os.SEEK_END)
            if f.read(len(MAGIC)) != MAGIC:
                return False
            f.seek(0)
            return make_reader(f).get_summary() is not None
    except (OSError, McapError, ValueError, EOFError, Exception):  # noqa: BLE001
        return False


@dataclass
class RecoverResult:
    path: Path
    messages: int
    dropped_bytes: int
    error: str
    sources: dict[str, tuple[str, int]]


def recover(path: str | Path, *, library: str = "imocap", fsync: bool = True) -> RecoverResult:
    """Rewrite the part of ``path`` that reads into a valid MCAP file in its place.

    Schemas, channels, metadata and messages are kept in file order; an "imocap.recovered" metadata
    record says how many bytes were dropped and why. Written to ``<path>.recovering`` then renamed over
    ``path``; on an error the temporary file is removed and the error propagates (the original stays).
    """
    path = Path(path)
    size = path.stat().st_size
    tmp = path.with_name(path.name + ".recovering")
    tmp.unlink(missing_ok=True)
    valid = scan(path)
    try:
        with open(tmp, "xb") as out:
            w = Writer(out, compression=CompressionType.ZSTD)
            w.start(profile=PROFILE, library=library)
            schema_ids: dict[int, int] = {}
            channel_ids: dict[int, int] = {}
            seen = ScanResult()

            def on_message(ch: Channel, m: Message) -> None:
                cid = channel_ids.get(ch.id)
                if cid is None:
                    sid = schema_ids.get(ch.schema_id, 0)
                    if not sid and ch.schema_id in seen.schemas:
                        s = seen.schemas[ch.schema_id]
                        sid = schema_ids[ch.schema_id] = w.register_schema(s.name, s.encoding, s.data)
                    cid = channel_ids[ch.id] = w.register_channel(ch.topic, ch.message_encoding, sid, ch.metadata)
                w.add_message(cid, m.log_time, m.data, m.publish_time, m.sequence)

            def on_metadata(md: Metadata) -> None:
                if md.name != SOURCES_RECORD:
                    w.add_metadata(md.name, dict(md.metadata))

            # the prefix that reads, in file order (schemas are looked up in ``seen`` as they appear)
            with open(path, "rb") as raw:
                prefix = io.BytesIO(raw.read(valid.valid_bytes))
            reader = StreamReader(prefix, skip_magic=False, emit_chunks=True, validate_crcs=True)
            file_sources: dict[str, str] = {}
            try:
                for rec in reader.records:
                    inner = breakup_chunk(rec, validate_crc=True) if isinstance(rec, Chunk) else [rec]
                    for r in inner:
                        _note(r, seen, file_sources, on_message, on_metadata)
            except McapError:
                pass  # the end of the readable prefix
            w.add_metadata(
                "imocap.recovered",
                {"bytes_dropped": str(size - valid.valid_bytes), "reason": valid.error or "no summary"},
            )
            w.add_metadata(SOURCES_RECORD, encode_sources(valid.sources))
            w.finish()
            out.flush()
            if fsync:
                os.fsync(out.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return RecoverResult(path, valid.message_count, size - valid.valid_bytes, valid.error, valid.sources)


def read_messages(
    path: str | Path,
    *,
    topics: Iterable[str] | None = None,
    start_ns: int | None = None,
    end_ns: int | None = None,
    topic_filter: Callable[[str], bool] | None = None,
) -> Iterator[tuple[str, Message, Schema | None]]:
    """(topic, message, schema) of a complete file in log-time order, start_ns ≤ log_time < end_ns."""
    with open(path, "rb") as f:
        r = make_reader(f)
        for schema, ch, m in r.iter_messages(
            topics=list(topics) if topics is not None else None,
            start_time=start_ns,
            end_time=end_ns,
            log_time_order=True,
        ):
            if topic_filter is None or topic_filter(ch.topic):
                yield ch.topic, m, schema


def file_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    """The metadata records of a file by name (the last one of each name), complete or not."""
    if is_complete(path):
        with open(path, "rb") as f:
            return {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
    return {m.name: dict(m.metadata) for m in scan(path).metadata}


def file_summary(path: str | Path) -> dict:
    """Start/end log time, message count, topics of a complete file (zeros for an incomplete one)."""
    try:
        with open(path, "rb") as f:
            s = make_reader(f).get_summary()
    except Exception:  # noqa: BLE001
        s = None
    if s is None or s.statistics is None:
        return {"messages": 0, "start_ns": 0, "end_ns": 0, "topics": []}
    st = s.statistics
    return {
        "messages": st.message_count,
        "start_ns": st.message_start_time,
        "end_ns": st.message_end_time,
        "topics": sorted(c.topic for c in s.channels.values()),
    }


def dumps(data: dict) -> str:
    return json.dumps(data, separators=(",", ":"))
