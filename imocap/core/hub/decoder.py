"""Streaming hub frame decoder: bytes in any chunking → validated frames as arrays.

Rules (both implementations): at every sync word ``A5 5A`` (in stream order, skipping those inside
accepted frames) a candidate header must have version 1, at most ``max_nodes`` records and flags
0, else it is a bad header; a plausible candidate waits until its whole length has arrived, then
must pass the CRC, else it is a CRC error. A rejected candidate consumes nothing but its first
byte, so a frame that follows garbage, a false sync or a corrupted frame is still found. Bytes not
in an accepted frame are skipped (counted; a run of them before a frame is one resync). The
decoder never raises on input bytes. Sequence and clock handling is :mod:`timeline`.

``HubDecoder`` finds candidates and extracts records with numpy over the whole buffer; a buffer of
whole frames of one size, back to back from its start (the live case: reads of an intact stream), is
recognised with a few checks over all of it and taken at once (``_scan_frames``).
``ReferenceHubDecoder`` is the plain byte-by-byte version of the same rules (the documentation of
the logic; a test holds the two equal on random corrupted streams).
"""

from __future__ import annotations

import functools
import struct
from dataclasses import asdict, dataclass, field

import numpy as np

from imocap.core.hub.protocol import (
    CRC_SIZE,
    HEADER_SIZE,
    MAX_NODES,
    RECORD_DTYPE,
    RECORD_SIZE,
    SYNC,
    SYNC0,
    SYNC1,
    VERSION,
    crc16,
    frame_dtype,
    frame_size,
)
from imocap.core.hub.timeline import Timeline


@dataclass
class DecoderStats:
    """Counts since the decoder was made; every kind of error has its own counter."""

    bytes: int = 0
    frames: int = 0  # frames that passed the CRC (duplicates included)
    crc_errors: int = 0
    bad_headers: int = 0
    resyncs: int = 0
    skipped_bytes: int = 0
    truncated: int = 0  # incomplete frame at the end of the stream (flush)
    wrong_hub: int = 0
    duplicates: int = 0
    gap_events: int = 0
    missing_frames: int = 0
    hub_restarts: int = 0
    clock_jumps: int = 0

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


@dataclass
class DecodedFrames:
    """F frames with R node records in total (records are flattened, ``frame`` indexes them).

    Frame arrays [F]: hub_id, seq (unwrapped), t_ns (hub time, unwrapped, ns), rx_ns (host receive
    time). Record arrays [R]: frame, node_id, status, acc/gyr/mag [R, 3] int16 counts, temp int16.
    """

    hub_id: np.ndarray = field(default_factory=lambda: np.zeros(0, np.uint8))
    seq: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    t_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    rx_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    frame: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    node_id: np.ndarray = field(default_factory=lambda: np.zeros(0, np.uint8))
    status: np.ndarray = field(default_factory=lambda: np.zeros(0, np.uint8))
    acc: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int16))
    gyr: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int16))
    mag: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int16))
    temp: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int16))
    #: [F, K] RECORD_DTYPE, the same records frame by frame, when every frame has K records (else None).
    grid: np.ndarray | None = field(default=None, compare=False)

    @property
    def n_frames(self) -> int:
        return int(self.seq.shape[0])

    @property
    def n_records(self) -> int:
        return int(self.node_id.shape[0])

    def equals(self, other: DecodedFrames) -> bool:
        """Whether the frames and records are equal (``grid`` is another view of them and not compared)."""
        return all(np.array_equal(getattr(self, k), getattr(other, k)) for k in _ARRAY_FIELDS)

    @staticmethod
    def concat(parts: list[DecodedFrames]) -> DecodedFrames:
        parts = [p for p in parts if p.n_frames]
        if not parts:
            return DecodedFrames()
        out = {}
        offset = 0
        frames = []
        for p in parts:
            frames.append(p.frame + offset)
            offset += p.n_frames
        for k in _ARRAY_FIELDS:
            out[k] = np.concatenate(frames) if k == "frame" else np.concatenate([getattr(p, k) for p in parts])
        return DecodedFrames(**out)


_ARRAY_FIELDS = tuple(k for k in DecodedFrames.__dataclass_fields__ if k != "grid")


@dataclass(frozen=True)
class _ReadTimes:
    """Receive times of several reads in one buffer: read i's bytes end at buffer offset ``ends[i]``."""

    ends: list[int]
    times: list[int]

    def at(self, frame_ends: np.ndarray) -> np.ndarray:
        """[F] receive time of the read holding each frame's last byte (``frame_ends``: exclusive offsets)."""
        i = np.searchsorted(np.asarray(self.ends, np.int64), frame_ends, side="left")
        return np.asarray(self.times, np.int64)[np.minimum(i, len(self.times) - 1)]

    def every(self, size: int, count: int) -> list[int]:
        """``at`` for ``count`` frames of ``size`` bytes from offset 0, all within the reads (the frame path)."""
        out, i, ends = [], 0, self.ends
        for end in range(size, size * count + 1, size):
            while ends[i] < end:
                i += 1
            out.append(self.times[i])
        return out


def _rx(rx_ns, frame_ends: np.ndarray) -> np.ndarray:
    """[F] receive times: one for all frames (an int) or per frame from their reads (_ReadTimes)."""
    if isinstance(rx_ns, _ReadTimes):
        return rx_ns.at(frame_ends)
    return np.full(frame_ends.shape[0], rx_ns, np.int64)


def _plausible(version: int, n: int, flags: int, max_nodes: int) -> bool:
    return version == VERSION and n <= max_nodes and flags == 0


class _Base:
    def __init__(self, *, max_nodes: int = MAX_NODES, hub_id: int | None = None) -> None:
        if not 0 <= max_nodes <= MAX_NODES:
            raise ValueError(f"max_nodes must be 0–{MAX_NODES}")
        self.max_nodes = max_nodes
        self.hub_id = hub_id
        self.stats = DecoderStats()
        self.timeline = Timeline()
        self._buf = bytearray()
        self._skipping = False

    def reset_buffer(self) -> None:
        """Forget a partial frame (after the port was closed and reopened); counters and clock stay."""
        if self._buf:
            self.stats.skipped_bytes += len(self._buf)
            self._skipping = True
        self._buf = bytearray()

    def _sync_stats(self) -> None:
        for k, v in vars(self.timeline.stats).items():  # flat ints: no deep copy (asdict cost ~30 us a call)
            setattr(self.stats, k, v)

    def _accept_at(self, p: int, pos: int) -> None:
        if p > pos or self._skipping:
            self.stats.resyncs += 1
        self.stats.skipped_bytes += p - pos
        self._skipping = False

    def feed(self, data: bytes, rx_ns: int = 0) -> DecodedFrames:
        """Append received bytes (rx_ns: receive time, ns) and return the frames now complete."""
        self.stats.bytes += len(data)
        self._buf += data
        return self._scan(rx_ns, final=False)

    def feed_reads(self, reads: list[tuple[bytes, int]]) -> DecodedFrames:
        """Several reads at once, each ``(bytes, receive time ns)`` in order: the frames now complete, each
        stamped with the receive time of the read that brought its last byte (as if fed one read at a time)."""
        ends, times = [], []
        for data, rx_ns in reads:
            self.stats.bytes += len(data)
            self._buf += data
            ends.append(len(self._buf))
            times.append(rx_ns)
        if not ends:
            return DecodedFrames()
        return self._scan(_ReadTimes(ends, times), final=False)

    @property
    def buffered(self) -> int:
        """Bytes received and not yet part of a decoded or skipped frame (a partial frame)."""
        return len(self._buf)

    def flush(self, rx_ns: int = 0) -> DecodedFrames:
        """End of stream: decode what is left in the buffer."""
        return self._scan(rx_ns, final=True)

    def _scan(self, rx_ns: int | _ReadTimes, final: bool) -> DecodedFrames:
        raise NotImplementedError


class HubDecoder(_Base):
    """Vectorised streaming decoder. ``feed(bytes, rx_ns)`` → DecodedFrames; ``flush()`` at end of stream."""

    def __init__(self, *, max_nodes: int = MAX_NODES, hub_id: int | None = None, fast: bool = True) -> None:
        super().__init__(max_nodes=max_nodes, hub_id=hub_id)
        self.fast = fast  # False: every buffer takes the general scan (the tests' reference for _scan_frames)

    def _scan(self, rx_ns: int, final: bool) -> DecodedFrames:
        buf = self._buf
        n = len(buf)
        if n == 0:
            return DecodedFrames()
        if self.fast and not final:
            out = self._scan_frames(rx_ns)
            if out is not None:
                return out
        arr = np.frombuffer(buf, dtype=np.uint8)
        cand = np.flatnonzero((arr[:-1] == SYNC0) & (arr[1:] == SYNC1)) if n >= 2 else np.zeros(0, np.int64)
        has_header = cand + HEADER_SIZE <= n
        hc = cand[has_header]
        versions = np.zeros(cand.shape[0], np.int64)
        counts = np.zeros(cand.shape[0], np.int64)
        flags = np.zeros(cand.shape[0], np.int64)
        versions[has_header] = arr[hc + 2]
        counts[has_header] = arr[hc + 10]
        flags[has_header] = arr[hc + 11]
        plausible = has_header & (versions == VERSION) & (counts <= self.max_nodes) & (flags == 0)
        lengths = HEADER_SIZE + RECORD_SIZE * counts + 2
        mv = memoryview(buf)
        starts: list[int] = []
        ns: list[int] = []
        pos = 0
        keep_from = None
        st = self.stats
        for p, ok, hh, L in zip(cand.tolist(), plausible.tolist(), has_header.tolist(), lengths.tolist(), strict=True):
            if p < pos:
                continue
            if not hh:
                if final:
                    st.truncated += 1
                    continue
                keep_from = p
                break
            if not ok:
                st.bad_headers += 1
                continue
            if p + L > n:
                if final:
                    st.truncated += 1
                    continue
                keep_from = p
                break
            if crc16(mv[p + 2 : p + L - 2]) != (buf[p + L - 2] | (buf[p + L - 1] << 8)):
                st.crc_errors += 1
                continue
            self._accept_at(p, pos)
            starts.append(p)
            ns.append((L - HEADER_SIZE - 2) // RECORD_SIZE)
            pos = p + L
        if keep_from is None:
            keep_from = n if final or buf[n - 1] != SYNC0 else max(pos, n - 1)
        if keep_from > pos:
            st.skipped_bytes += keep_from - pos
            self._skipping = True
        out = self._extract(arr, starts, ns, rx_ns)
        del mv
        self._buf = bytearray(buf[keep_from:])
        return out

    def _scan_frames(self, rx_ns: int | _ReadTimes) -> DecodedFrames | None:
        """The buffer as F whole frames of one size from its start, then at most the start of the next one;
        None (and nothing changed) unless every frame has the first one's valid header (sync, version, record
        count, flags), a good CRC and the configured hub, and the tail is what the general scan keeps waiting.

        The general scan accepts exactly these frames then (each candidate inside an accepted frame is
        skipped), so the stats and the frames are the same; only the search for candidates is left out. The
        checks run per frame on Python ints (a read-batch holds ~10 frames: fewer operations than arrays).
        """
        buf = self._buf
        n = len(buf)
        if n < HEADER_SIZE or buf[0] != SYNC0 or buf[1] != SYNC1:
            return None
        K = buf[10]
        if not _plausible(buf[2], K, buf[11], self.max_nodes):
            return None
        L = frame_size(K)
        F = n // L
        if F == 0 or not _waits_for_more(buf, F * L, self.max_nodes):
            return None
        hubs, seqs, times = [], [], []
        with memoryview(buf) as mv:
            for o, (sync, version, hub, seq, t, count, flags, crc) in zip(
                range(0, F * L, L), _frame_struct(K).iter_unpack(mv[: F * L]), strict=True
            ):
                if sync != SYNC or version != VERSION or count != K or flags or self.hub_id not in (None, hub):
                    return None
                if crc16(mv[o + 2 : o + L - 2]) != crc:
                    return None
                hubs.append(hub)
                seqs.append(seq)
                times.append(t)
        if self._skipping:  # _accept_at for the first frame; the others follow the frame before
            self.stats.resyncs += 1
            self._skipping = False
        self.stats.frames += F
        rx = np.array(rx_ns.every(L, F) if isinstance(rx_ns, _ReadTimes) else [rx_ns] * F, np.int64)
        regular = self.timeline.regular(seqs, times, rx)
        keep, useq, t_ns = (None, *regular) if regular else self.timeline.process(seqs, times, rx)
        self._sync_stats()
        u8 = np.frombuffer(buf, np.uint8, count=F * L).reshape(F, L)
        grid = u8[:, HEADER_SIZE : L - CRC_SIZE].copy().view(RECORD_DTYPE)  # [F, K]
        del u8
        self._buf = bytearray(buf[F * L :])
        hub = np.array(hubs, np.uint8)
        if keep is None or keep.all():
            return _from_grid(grid, hub, useq, t_ns, rx)
        if not keep.any():
            return DecodedFrames()
        return _from_grid(grid[keep], hub[keep], useq[keep], t_ns[keep], rx[keep])

    def _extract(self, arr: np.ndarray, starts: list[int], ns: list[int], rx_ns: int) -> DecodedFrames:
        F = len(starts)
        if F == 0:
            self._sync_stats()
            return DecodedFrames()
        self.stats.frames += F
        P = np.asarray(starts, dtype=np.int64)
        N = np.asarray(ns, dtype=np.int64)
        hub = arr[P + 3]
        seq = arr[P + 4].astype(np.int64) | (arr[P + 5].astype(np.int64) << 8)
        t = (
            arr[P + 6].astype(np.int64)
            | (arr[P + 7].astype(np.int64) << 8)
            | (arr[P + 8].astype(np.int64) << 16)
            | (arr[P + 9].astype(np.int64) << 24)
        )
        keep = np.ones(F, bool)
        if self.hub_id is not None:
            wrong = hub != self.hub_id
            self.stats.wrong_hub += int(wrong.sum())
            keep &= ~wrong
        rx = _rx(rx_ns, P + HEADER_SIZE + RECORD_SIZE * N + 2)
        idx = np.flatnonzero(keep)
        k2, useq, t_ns = self.timeline.process(seq[idx], t[idx], rx[idx])
        idx = idx[k2]
        useq, t_ns = useq[k2], t_ns[k2]
        self._sync_stats()
        # records: contiguous run of equal-size frames → one [F, K] copy (the grid); else gather
        P, N = P[idx], N[idx]
        if idx.shape[0] == 0:
            return DecodedFrames()
        if np.all(N == N[0]) and (idx.shape[0] == 1 or np.all(np.diff(P) == frame_size(int(N[0])))):
            k = int(N[0])
            frames = np.frombuffer(arr, dtype=frame_dtype(k), count=P.shape[0], offset=int(P[0]))
            return _from_grid(frames["records"].copy(), hub[idx], useq, t_ns, rx[idx])
        total = int(N.sum())
        rec_starts = np.repeat(P + HEADER_SIZE, N) + RECORD_SIZE * (np.arange(total) - np.repeat(np.cumsum(N) - N, N))
        gather = rec_starts[:, None] + np.arange(RECORD_SIZE)[None, :]
        rec = arr[gather].view(RECORD_DTYPE).reshape(-1)
        frame_index = np.repeat(np.arange(P.shape[0]), N)
        return DecodedFrames(
            hub_id=hub[idx].copy(),
            seq=useq,
            t_ns=t_ns,
            rx_ns=rx[idx],
            frame=frame_index,
            node_id=rec["node_id"].copy(),
            status=rec["status"].copy(),
            acc=rec["acc"].copy(),
            gyr=rec["gyr"].copy(),
            mag=rec["mag"].copy(),
            temp=rec["temp"].copy(),
        )


#: Header bytes every frame of a run must share with the first: sync, version, record count, flags.
_CHECKED_HEADER = np.array([0, 1, 2, 10, 11])


def _waits_for_more(buf: bytearray, pos: int, max_nodes: int) -> bool:
    """Whether the general scan, with a frame accepted up to ``pos``, would keep ``buf[pos:]`` waiting with no
    byte skipped and no error counted: nothing, a lone first sync byte, or the start of a plausible frame."""
    rest = len(buf) - pos
    if rest == 0:
        return True
    if rest == 1:
        return buf[pos] == SYNC0
    if buf[pos] != SYNC0 or buf[pos + 1] != SYNC1:
        return False
    if rest < HEADER_SIZE:
        return True
    count = buf[pos + 10]
    return _plausible(buf[pos + 2], count, buf[pos + 11], max_nodes) and frame_size(count) > rest


def _from_grid(grid: np.ndarray, hub, seq, t_ns, rx_ns) -> DecodedFrames:
    """DecodedFrames of F frames of K records each, ``grid`` [F, K] RECORD_DTYPE (C-contiguous); the record
    arrays are views of it."""
    F, K = grid.shape
    rec = grid.reshape(-1)
    return DecodedFrames(
        hub_id=hub,
        seq=seq,
        t_ns=t_ns,
        rx_ns=rx_ns,
        frame=_frame_index(F, K),
        node_id=rec["node_id"],
        status=rec["status"],
        acc=rec["acc"],
        gyr=rec["gyr"],
        mag=rec["mag"],
        temp=rec["temp"],
        grid=grid,
    )


_FRAME_INDEX: dict[tuple[int, int], np.ndarray] = {}


def _frame_index(F: int, K: int) -> np.ndarray:
    """[F·K] int64: each record's frame, for F frames of K records (read-only, kept per shape)."""
    got = _FRAME_INDEX.get((F, K))
    if got is None:
        got = np.repeat(np.arange(F, dtype=np.int64), K)
        got.flags.writeable = False
        if len(_FRAME_INDEX) < 64:
            _FRAME_INDEX[(F, K)] = got
    return got


@functools.cache
def _frame_struct(n_nodes: int) -> struct.Struct:
    """A whole frame of ``n_nodes`` records as struct reads it: the header's fields, the records skipped, the CRC."""
    return struct.Struct(f"<2sBBHIBB{RECORD_SIZE * n_nodes}xH")


_HEADER = struct.Struct("<2sBBHIBB")
_RECORD = struct.Struct("<BB3h3h3hh")


class ReferenceHubDecoder(_Base):
    """Plain version of :class:`HubDecoder`: byte search, struct unpacking, one frame at a time."""

    def _scan(self, rx_ns: int, final: bool) -> DecodedFrames:
        buf = self._buf
        st = self.stats
        n = len(buf)
        pos = 0  # end of the last accepted frame
        i = 0  # where to look for the next sync
        keep_from = None
        frames = []
        while True:
            j = buf.find(SYNC, i)
            if j < 0:
                break
            if j + HEADER_SIZE > n:
                if final:
                    st.truncated += 1
                    i = j + 1
                    continue
                keep_from = j
                break
            _, version, hub, seq, t, count, flags = _HEADER.unpack_from(buf, j)
            if not _plausible(version, count, flags, self.max_nodes):
                st.bad_headers += 1
                i = j + 1
                continue
            L = frame_size(count)
            if j + L > n:
                if final:
                    st.truncated += 1
                    i = j + 1
                    continue
                keep_from = j
                break
            if crc16(bytes(buf[j + 2 : j + L - 2])) != int.from_bytes(buf[j + L - 2 : j + L], "little"):
                st.crc_errors += 1
                i = j + 1
                continue
            self._accept_at(j, pos)
            st.frames += 1
            records = [_RECORD.unpack_from(buf, j + HEADER_SIZE + RECORD_SIZE * r) for r in range(count)]
            frames.append((hub, seq, t, records, j + L))
            pos = i = j + L
        if keep_from is None:
            keep_from = n if final or n == 0 or buf[n - 1] != SYNC0 else max(pos, n - 1)
        if keep_from > pos:
            st.skipped_bytes += keep_from - pos
            self._skipping = True
        self._buf = bytearray(buf[keep_from:])
        return self._build(frames, rx_ns)

    def _build(self, frames, rx_ns: int | _ReadTimes) -> DecodedFrames:
        cols: dict[str, list] = {k: [] for k in _ARRAY_FIELDS}
        f_out = 0
        for hub, seq, t, records, end in frames:
            if self.hub_id is not None and hub != self.hub_id:
                self.stats.wrong_hub += 1
                continue
            rx = int(_rx(rx_ns, np.array([end]))[0])
            keep, useq, t_ns = self.timeline.step(seq, t, rx)
            if not keep:
                continue
            cols["hub_id"].append(hub)
            cols["seq"].append(useq)
            cols["t_ns"].append(t_ns)
            cols["rx_ns"].append(rx)
            for r in records:
                cols["frame"].append(f_out)
                cols["node_id"].append(r[0])
                cols["status"].append(r[1])
                cols["acc"].append(r[2:5])
                cols["gyr"].append(r[5:8])
                cols["mag"].append(r[8:11])
                cols["temp"].append(r[11])
            f_out += 1
        self._sync_stats()
        empty = DecodedFrames()
        out = {}
        for k, v in cols.items():
            proto = getattr(empty, k)
            out[k] = np.asarray(v, dtype=proto.dtype).reshape((-1,) + proto.shape[1:])
        return DecodedFrames(**out)
