"""``imocap hub-sim``: a virtual hub writing real frames to a pty, a TCP socket or a file.

The ingest opens the pty as a real serial port (``--pty /tmp/imocap-hub`` makes that path a link
to the current ``/dev/pts/N``), or connects to ``socket://HOST:PORT`` (``--tcp``). Real-time pace
by default, ``--fast`` for as fast as the reader takes it. Faults: bit flips, dropped bytes,
garbage bursts, truncated frames (rates per frame), a node dropping out, clock jumps, and
unplugging the port for a while. A JSON report at exit counts what was written and what was lost.
"""

from __future__ import annotations

import fcntl
import json
import os
import select
import signal
import socket
import struct
import sys
import termios
import threading
import time
import tty
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import typer

from imocap.cli.errors import CliError


class PtyOut:
    """A pty whose slave path is linked at ``link``; unplug closes it (the path disappears)."""

    kind = "pty"

    def __init__(self, link: str) -> None:
        self.link = Path(link)
        self.master: int | None = None
        self.slave: int | None = None
        self.path = ""
        self.discarded_bytes = 0  # written but never read when the port closed

    @property
    def plugged(self) -> bool:
        return self.master is not None

    def plug(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)  # no echo, no line editing, 8-bit clean before the reader sets its own mode
        # A sentinel speed: a reader opening the port sets its own (pyserial does), and pyserial also
        # flushes what was written before it opened, so until then frames count as dropped.
        attrs = termios.tcgetattr(self.slave)
        attrs[4] = attrs[5] = termios.B50
        termios.tcsetattr(self.slave, termios.TCSANOW, attrs)
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self.slave)
        tmp = self.link.with_name(self.link.name + ".tmp")
        try:
            tmp.unlink()
        except FileNotFoundError:
            pass
        os.symlink(self.path, tmp)
        os.replace(tmp, self.link)

    def reader_present(self) -> bool:
        return self.slave is not None and termios.tcgetattr(self.slave)[5] != termios.B50

    def pending(self) -> int:
        """Bytes written but not read yet by the reader."""
        if self.slave is None:
            return 0
        buf = fcntl.ioctl(self.slave, termios.TIOCINQ, struct.pack("i", 0))
        return struct.unpack("i", buf)[0]

    def drain(self, timeout: float = 15.0) -> int:
        """Wait until the reader took everything, or took nothing for 3 s; returns the bytes left (lost).

        Empty must hold for 0.1 s: the kernel moves bytes from the tty's flip buffer into the
        reader's queue asynchronously, so one zero reading can come before the last bytes."""
        t0 = time.monotonic()
        last, since = self.pending(), time.monotonic()
        while time.monotonic() - t0 < timeout and time.monotonic() - since < (0.1 if last == 0 else 3.0):
            time.sleep(0.005)
            now = self.pending()
            if now != last:
                last, since = now, time.monotonic()
        return last

    def unplug(self) -> None:
        self.discarded_bytes += self.drain()
        try:
            self.link.unlink()
        except FileNotFoundError:
            pass
        for fd in (self.master, self.slave):
            if fd is not None:
                os.close(fd)
        self.master = self.slave = None

    def write(self, data: bytes, offsets: np.ndarray) -> int:
        """Write whole frames; returns how many. Without a reader frames are dropped; with one, a full
        buffer waits (flow control, as USB does) up to 5 s, then drops the rest at a frame boundary."""
        if not self.reader_present():
            return 0
        written = 0
        total = len(data)
        mv = memoryview(data)
        stalled_since = None
        while written < total:
            try:
                written += os.write(self.master, mv[written:])
                stalled_since = None
            except BlockingIOError:
                stalled_since = stalled_since or time.monotonic()
                boundary = int(offsets[np.searchsorted(offsets, written)])
                if boundary == written and time.monotonic() - stalled_since > 5.0:
                    break
                select.select([], [self.master], [], 0.05)
        return int(np.searchsorted(offsets[1:], written, side="right"))

    def read_commands(self) -> bytes:
        if self.master is None:
            return b""
        try:
            return os.read(self.master, 4096)
        except (BlockingIOError, OSError):
            return b""

    def close(self) -> None:
        if self.plugged:
            self.unplug()


class TcpOut:
    """A TCP server for one reader at a time (``socket://HOST:PORT``); unplug stops listening."""

    kind = "tcp"

    def __init__(self, address: str) -> None:
        host, _, port = address.rpartition(":")
        if not host or not port.isdigit():
            raise CliError(f"--tcp wants HOST:PORT, e.g. 127.0.0.1:5760, got {address!r}")
        self.addr = (host, int(port))
        self.server: socket.socket | None = None
        self.client: socket.socket | None = None
        self.path = f"socket://{host}:{port}"

    @property
    def plugged(self) -> bool:
        return self.server is not None

    def plug(self) -> None:
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(self.addr)
        except OSError as e:
            s.close()
            raise CliError(f"cannot listen on {self.addr[0]}:{self.addr[1]} ({e})") from None
        s.listen(1)
        s.setblocking(False)
        self.server = s
        self.addr = s.getsockname()[:2]
        self.path = f"socket://{self.addr[0]}:{self.addr[1]}"

    def _accept(self) -> None:
        try:
            c, _ = self.server.accept()
        except BlockingIOError:
            return
        if self.client is not None:
            self.client.close()
        c.setblocking(True)
        c.settimeout(5.0)
        c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.client = c

    def connected(self) -> bool:
        if self.server is not None:
            self._accept()
        return self.client is not None

    def drain(self, timeout: float = 2.0) -> None:
        pass

    def unplug(self) -> None:
        if self.client is not None:
            try:
                self.client.shutdown(socket.SHUT_WR)
            except OSError:
                pass
            self.client.close()
            self.client = None
        if self.server is not None:
            self.server.close()
            self.server = None

    def write(self, data: bytes, offsets: np.ndarray) -> int:
        if not self.connected():
            return 0
        mv = memoryview(data)
        sent = 0
        try:
            while sent < len(data):
                sent += self.client.send(mv[sent:])
        except OSError:
            self.client.close()
            self.client = None
        return int(np.searchsorted(offsets[1:], sent, side="right"))

    def read_commands(self) -> bytes:
        if not self.connected():
            return b""
        try:
            r, _, _ = select.select([self.client], [], [], 0)
            if r:
                data = self.client.recv(4096)
                if not data:
                    self.client.close()
                    self.client = None
                return data
        except OSError:
            pass
        return b""

    def close(self) -> None:
        self.unplug()


class FileOut:
    kind = "file"

    def __init__(self, path: str) -> None:
        self.path = path
        self.f = None

    @property
    def plugged(self) -> bool:
        return self.f is not None

    def plug(self) -> None:
        self.f = sys.stdout.buffer if self.path == "-" else open(self.path, "ab")

    def unplug(self) -> None:
        if self.f is not None and self.f is not sys.stdout.buffer:
            self.f.close()
        self.f = None

    drain = lambda self, timeout=2.0: None  # noqa: E731

    def write(self, data: bytes, offsets: np.ndarray) -> int:
        self.f.write(data)
        return int(offsets.shape[0] - 1)

    def read_commands(self) -> bytes:
        return b""

    def close(self) -> None:
        if self.f is not None:
            self.f.flush()
        self.unplug()


@dataclass
class Report:
    port: str = ""
    nodes: dict = field(default_factory=dict)
    rate_hz: float = 0.0
    frames_generated: int = 0
    frames_written: int = 0
    frames_intact_written: int = 0
    frames_dropped_unplugged: int = 0
    frames_dropped_no_reader: int = 0
    unplugs: int = 0
    records_intact_written: dict = field(default_factory=dict)  # node id → records in intact written frames
    faults: dict = field(default_factory=dict)
    bytes_discarded_at_close: int = 0  # pty: written, never read by the time the port closed (lost)
    wall_s: float = 0.0


def _pairs(values: list[str], what: str, n: int) -> list[tuple[float, ...]]:
    out = []
    for v in values or []:
        try:
            parts = tuple(float(x) for x in v.split(":"))
        except ValueError:
            parts = ()
        if len(parts) != n:
            raise CliError(f"{what} wants {n} numbers separated by ':', got {v!r}")
        out.append(parts)
    return out


def load_source(recording: str | None, motion: str, seconds: float, rate_hz: float, seed: int):
    """The signals to play: a Recording file, else a procedural subject from imocap.core.sim."""
    from imocap.core.recording import Recording, RecordingError

    if recording:
        try:
            return Recording.load(recording)
        except RecordingError as e:
            raise CliError(str(e)) from None
    try:
        from imocap.core.sim import synthesize_recording
    except ImportError:
        raise CliError(
            "the procedural source (imocap.core.sim.synthesize_recording) is not available in this version; "
            "give --recording FILE.npz"
        ) from None
    from imocap.core.sim import SynthError

    try:
        return synthesize_recording(motion, seconds, rate_hz, seed=seed)
    except SynthError as e:
        raise CliError(f"hub-sim: {e}; or give --recording FILE.npz") from None


def run_hub(
    hub,
    out,
    *,
    seconds: float | None,
    realtime: bool,
    wait_start: bool,
    unplugs: list[tuple[float, float]],
    faults,
    seed: int,
    stop: threading.Event,
    ready_line: bool = True,
) -> Report:
    """Play ``hub`` into ``out`` until done or stopped; returns the report."""
    from imocap.core.hub.faults import FaultLog, corrupt
    from imocap.core.hub.protocol import Command, find_commands

    rate = hub.cfg.rate_hz
    rng = np.random.default_rng(seed)
    flog = FaultLog()
    rep = Report(rate_hz=rate, nodes={n.node_id: n.sensor for n in hub.nodes})
    rep.records_intact_written = {n.node_id: 0 for n in hub.nodes}
    windows = [(int(round(a * rate)), int(round((a + d) * rate))) for a, d in unplugs]
    total = None if seconds is None else int(round(seconds * rate))
    out.plug()
    rep.port = out.path
    if ready_line:
        print(
            f"hub-sim: {len(hub.nodes)} nodes at {rate:g} Hz → {out.path} ({out.kind})"
            + (", waiting for START" if wait_start else ""),
            flush=True,
        )
    if wait_start and out.kind != "file":
        while not stop.is_set():
            if Command.START in find_commands(out.read_commands()):
                break
            stop.wait(0.005)
    t_start = time.monotonic()
    i = 0
    max_chunk = max(1, int(rate * 0.01)) if realtime else 1000
    while not stop.is_set() and (total is None or i < total):
        if realtime:
            due = int((time.monotonic() - t_start) * rate) + 1
            n = min(due - i, max_chunk)
            if n <= 0:
                time.sleep(max(0.0, (i + 1) / rate - (time.monotonic() - t_start)))
                continue
        else:
            n = max_chunk
        if total is not None:
            n = min(n, total - i)
        for a, b in windows:  # chunks never straddle an unplug boundary
            if i < a < i + n:
                n = a - i
            if i < b < i + n:
                n = b - i
        unplugged = any(a <= i < b for a, b in windows)
        if unplugged:
            if out.plugged:
                out.unplug()
                rep.unplugs += 1
            rep.frames_dropped_unplugged += n
            rep.frames_generated += n
            i += n
            continue
        if not out.plugged:
            out.plug()
        chunk = hub.chunk(i, n)
        data, intact = corrupt(chunk.data, chunk.offsets, faults, rng, flog)
        offsets = chunk.offsets
        if faults.any:  # corruption changes lengths: frame ends are unknown, count by bytes as whole chunk
            offsets = np.array([0, len(data)], np.int64)
            written = out.write(data, offsets) * n
        else:
            written = out.write(data, offsets)
        rep.frames_generated += n
        rep.frames_written += written
        rep.frames_dropped_no_reader += n - written
        ok = intact[:written]
        rep.frames_intact_written += int(ok.sum())
        act = hub.active(np.arange(i, i + written))[ok]
        for k, node in enumerate(hub.nodes):
            rep.records_intact_written[node.node_id] += int(act[:, k].sum())
        if Command.STOP in find_commands(out.read_commands()):
            pass  # a STOP from the host is acknowledged by carrying on: the real hub keeps its clock running
        i += n
    out.close()
    rep.bytes_discarded_at_close = getattr(out, "discarded_bytes", 0)
    rep.faults = flog.as_dict()
    rep.wall_s = time.monotonic() - t_start
    return rep


def hub_sim(
    recording: str = typer.Option(None, "--recording", "-r", help="Recording .npz to play (default: procedural)."),
    motion: str = typer.Option("walk", "--motion", help="Procedural motion when no --recording is given."),
    source_seconds: float = typer.Option(20.0, "--source-seconds", help="Length of the procedural source (it loops)."),
    seconds: float = typer.Option(
        None, "--seconds", help="Frames to write, in seconds of hub time (default: forever)."
    ),
    rate: float = typer.Option(1000.0, "--rate", help="Hub frame rate, Hz (60–1000 typical)."),
    nodes: int = typer.Option(None, "--nodes", help="Number of nodes 1–16 (default: one per recording sensor)."),
    part: str = typer.Option("icm20602_mmc3416", "--part", help="Part model for counts: icm20602_mmc3416 or mpu9150."),
    mag_divider: int = typer.Option(2, "--mag-divider", help="Magnetometer every N-th frame (2: 500 Hz at 1 kHz)."),
    hub_id: int = typer.Option(1, "--hub-id"),
    pty: str = typer.Option(None, "--pty", help="Create a pty and link its path here (the ingest's --port)."),
    tcp: str = typer.Option(None, "--tcp", help="Serve frames on HOST:PORT (ingest --port socket://HOST:PORT)."),
    out_file: str = typer.Option(None, "--out", help="Write frames to a file ('-': stdout)."),
    fast: bool = typer.Option(False, "--fast", help="As fast as the reader takes them (default: real time)."),
    wait_start: bool = typer.Option(False, "--wait-start", help="Stream only after the host sends START."),
    flip_rate: float = typer.Option(0.0, "--flip-rate", help="Probability per frame of one flipped bit."),
    drop_rate: float = typer.Option(0.0, "--drop-rate", help="Probability per frame of one lost byte."),
    garbage_rate: float = typer.Option(
        0.0, "--garbage-rate", help="Probability per frame of a garbage burst before it."
    ),
    truncate_rate: float = typer.Option(0.0, "--truncate-rate", help="Probability per frame of being cut short."),
    dropout: list[str] = typer.Option(None, "--dropout", help="NODE:START_S:DURATION_S, a node leaves the frames."),
    clock_jump: list[str] = typer.Option(None, "--clock-jump", help="AT_S:JUMP_S, the hub timestamp jumps."),
    unplug: list[str] = typer.Option(None, "--unplug", help="AT_S:DURATION_S, the port closes for a while."),
    seed: int = typer.Option(0, "--seed"),
    report: str = typer.Option(None, "--report", help="Write the JSON report here at exit."),
    subject: str = typer.Option("demo/s01", "--subject", help="Subject for --write-ingest-config."),
    write_ingest_config: str = typer.Option(None, "--write-ingest-config", help="Write a matching ingest json5."),
) -> None:
    """Turn synthetic (or recorded) MIMU signals into real hub frames on a pty, a socket or a file."""
    from imocap.cli._proc import setup_logging
    from imocap.core.hub.faults import FaultRates
    from imocap.core.hub.parts import PartError
    from imocap.core.hub.virtual_hub import ClockJump, Dropout, VirtualHub, VirtualHubConfig

    setup_logging()
    outs = [o for o in (pty, tcp, out_file) if o]
    if len(outs) != 1:
        raise CliError("give exactly one of --pty PATH, --tcp HOST:PORT or --out FILE")
    drops = [Dropout(int(a), b, c) for a, b, c in _pairs(dropout, "--dropout", 3)]
    jumps = [ClockJump(a, b) for a, b in _pairs(clock_jump, "--clock-jump", 2)]
    unplugs = _pairs(unplug, "--unplug", 2)
    rec = load_source(recording, motion, source_seconds, max(rate, 100.0), seed)
    try:
        hub = VirtualHub(
            rec,
            VirtualHubConfig(
                rate_hz=rate,
                n_nodes=nodes,
                part=part,
                mag_divider=mag_divider,
                hub_id=hub_id,
                dropouts=tuple(drops),
                clock_jumps=tuple(jumps),
            ),
        )
    except (ValueError, PartError) as e:
        raise CliError(f"hub-sim: {e}") from None
    if write_ingest_config:
        doc = {"ingest": {"subject": subject, "nodes": hub.ingest_nodes(subject)}}
        Path(write_ingest_config).write_text(json.dumps(doc, indent=2))
    out = PtyOut(pty) if pty else TcpOut(tcp) if tcp else FileOut(out_file)
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    faults = FaultRates(flip=flip_rate, drop=drop_rate, garbage=garbage_rate, truncate=truncate_rate)
    rep = run_hub(
        hub,
        out,
        seconds=seconds,
        realtime=not fast,
        wait_start=wait_start,
        unplugs=unplugs,
        faults=faults,
        seed=seed,
        stop=stop,
    )
    text = json.dumps(rep.__dict__)
    if report:
        Path(report).write_text(text)
    print(f"hub-sim: done {text}", file=sys.stderr, flush=True)


def register(app: typer.Typer) -> None:
    app.command("hub-sim")(hub_sim)
