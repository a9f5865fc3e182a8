"""Per-sensor checkpoints of the filter state, and the rule that decides whether to resume from one.

One file per sensor, ``<state_dir>/<site>/<person>/<sensor>.ckpt``, so that replicas sharing a
directory (a compose volume) never write the same file, and a sensor that moves to another
replica when the number of shards changes is resumed there. A file holds the sensor's full
``Ekf2State`` (``to_dict``: orientation, covariance, biases, magnetic reference, detectors) plus

- ``t_last_ns``: hub time of the last sample folded into the state (its orientation was published
  before the file was written: the service saves only after publishing);
- ``rx_last_ns``: that sample's receive time (ingest's wall clock, 0 when unknown);
- ``wall_ns``: when the file was written; ``filter`` and ``params_json``: how the state was made.

Written atomically (a temporary file, then ``os.replace``), so a replica killed mid-write leaves
the previous checkpoint. See services/fusion/README.md, "Restart and resume", for the rule.

File layout (format 2): the line ``IMOCAP-CKPT\n``, a little-endian uint32 header length, the header
(UTF-8 JSON: the fields above and ``arrays``, a list of ``[name, dtype, shape, offset]``), then the
arrays' bytes. One write of a few kB: a replica saves every sensor once a second, and the format 1
``.npz`` (a zip member per state field, ~90 of them) cost ~7 ms of CPU per sensor and save, 8 % of a
core for 12 sensors. A format 1 ``<sensor>.npz`` is still read when no ``.ckpt`` exists.
"""

from __future__ import annotations

import functools
import json
import os
import struct
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from imocap.core.fusion.state import FIELDS, N_ROWS, OFFSETS, Ekf2State

FORMAT = 2
MAGIC = b"IMOCAP-CKPT\n"
_LEN = struct.Struct("<I")


class CheckpointError(ValueError):
    """A checkpoint file exists but cannot be used; the message says which and why."""


@dataclass(frozen=True)
class Mark:
    """The last sample a sensor's published orientations cover: hub time, and receive time (0: unknown)."""

    t_ns: int
    rx_ns: int = 0

    def covers(self, t_ns: np.ndarray, rx_ns: np.ndarray | None) -> np.ndarray:
        """[T] bool: samples at or before the mark, received no later (replayed history, redelivery).

        A sample with an earlier hub time but a later receive time belongs to a new hub session
        (the hub restarted while the replica was down) and is not covered.
        """
        old = np.asarray(t_ns, dtype=np.int64) <= self.t_ns
        if rx_ns is not None and self.rx_ns > 0:
            old &= np.asarray(rx_ns, dtype=np.int64) <= self.rx_ns
        return old


@dataclass(frozen=True)
class PackedState:
    """One sensor's state as the bank holds it: its packed row [N_ROWS] (imocap.core.fusion.state's OFFSETS)
    and t_prev_ns. A checkpoint is written from it as it is: the row holds the fields in FIELDS order, float64,
    so its bytes are the file's arrays; unpacking ~90 fields first cost ~0.6 ms of the ~1.2 ms of a save."""

    row: np.ndarray
    t_prev_ns: int


@functools.cache
def _packed_index() -> str:
    """The ``arrays`` index (JSON) of a packed one-sensor state: what :meth:`Ekf2State.to_dict` of it would
    list, in that order (encoding it cost ~0.1 ms a save)."""
    index = [[name, "<f8", [1, *shape], OFFSETS[name] * 8] for name, shape, _ in FIELDS]
    index.append(["t_prev_ns", "<i8", [1], N_ROWS * 8])
    return json.dumps(index)


def _arrays(state: Ekf2State | PackedState) -> tuple[str, list[bytes]]:
    """The file's ``arrays`` index (JSON) and the arrays' bytes."""
    if isinstance(state, PackedState):
        index = _packed_index()
        row = np.ascontiguousarray(state.row, dtype="<f8")
        if row.shape != (N_ROWS,):
            raise ValueError(f"checkpoint: a packed state row has shape {row.shape}, expected ({N_ROWS},)")
        return index, [row.tobytes(), np.array([state.t_prev_ns], "<i8").tobytes()]
    index, blobs, offset = [], [], 0
    for name, a in state.to_dict().items():
        a = np.ascontiguousarray(a)
        index.append([name, a.dtype.str, list(a.shape), offset])
        blobs.append(a.tobytes())
        offset += a.nbytes
    return json.dumps(index), blobs


@dataclass
class Checkpoint:
    subject: str
    sensor: str
    state: Ekf2State | PackedState  # one sensor (loaded: an Ekf2State; saved from the bank: packed)
    t_last_ns: int
    rx_last_ns: int
    wall_ns: int
    filter: str
    params_json: str
    writer: str = ""

    @property
    def mark(self) -> Mark:
        return Mark(self.t_last_ns, self.rx_last_ns)

    def already_published(self, t_ns: np.ndarray, rx_ns: np.ndarray | None) -> np.ndarray:
        """[T] bool: samples the saved state already holds (see :meth:`Mark.covers`)."""
        return self.mark.covers(t_ns, rx_ns)


def path_for(state_dir: Path, subject: str, sensor: str) -> Path:
    site, person = subject.split("/")
    return Path(state_dir) / site / person / f"{sensor}.ckpt"


def save(state_dir: Path, ck: Checkpoint) -> Path:
    """Write ``ck`` atomically; returns the file's path."""
    path = path_for(state_dir, ck.subject, ck.sensor)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    index, blobs = _arrays(ck.state)
    meta = json.dumps(
        {
            "format": FORMAT,
            "subject": ck.subject,
            "sensor": ck.sensor,
            "t_last_ns": int(ck.t_last_ns),
            "rx_last_ns": int(ck.rx_last_ns),
            "wall_ns": int(ck.wall_ns),
            "filter": ck.filter,
            "writer": ck.writer,
            "params_json": ck.params_json,
        }
    )
    header = f'{meta[:-1]}, "arrays": {index}}}'.encode()
    with open(tmp, "wb") as f:
        f.write(b"".join([MAGIC, _LEN.pack(len(header)), header, *blobs]))
    os.replace(tmp, path)
    return path


def load(state_dir: Path, subject: str, sensor: str) -> Checkpoint | None:
    """The checkpoint of one sensor, None when there is none; CheckpointError when it is unusable."""
    path = path_for(state_dir, subject, sensor)
    old = path.with_suffix(".npz")
    if not path.exists():
        if not old.exists():
            return None
        path = old
    try:
        meta, d = _read_npz(path) if path.suffix == ".npz" else _read(path)
    except Exception as e:  # noqa: BLE001 - any unreadable file is reported, not raised through
        raise CheckpointError(f"saved state {path} is unreadable ({type(e).__name__}: {e})") from None
    if meta.get("format") not in (1, FORMAT):
        raise CheckpointError(f"saved state {path} has format {meta.get('format')!r}, this version reads 1 and 2")
    try:
        state = Ekf2State.from_dict(d)
    except ValueError as e:
        raise CheckpointError(f"saved state {path}: {e}") from None
    if state.n_sensors != 1:
        raise CheckpointError(f"saved state {path} holds {state.n_sensors} sensors, expected 1")
    return Checkpoint(
        subject=subject,
        sensor=sensor,
        state=state,
        t_last_ns=int(meta["t_last_ns"]),
        rx_last_ns=int(meta.get("rx_last_ns", 0)),
        wall_ns=int(meta["wall_ns"]),
        filter=str(meta.get("filter", "")),
        params_json=str(meta["params_json"]),
        writer=str(meta.get("writer", "")),
    )


def _read(path: Path) -> tuple[dict, dict[str, np.ndarray]]:
    """Format 2: the header and the state arrays of a ``.ckpt`` file."""
    data = path.read_bytes()
    if not data.startswith(MAGIC):
        raise ValueError("not an imocap checkpoint (no IMOCAP-CKPT line)")
    start = len(MAGIC) + _LEN.size
    (n,) = _LEN.unpack_from(data, len(MAGIC))
    meta = json.loads(data[start : start + n])
    body = memoryview(data)[start + n :]
    arrays = {}
    for name, dtype, shape, offset in meta["arrays"]:
        dt = np.dtype(dtype)
        count = int(np.prod(shape)) if shape else 1
        arrays[name] = np.frombuffer(body, dtype=dt, count=count, offset=int(offset)).reshape(shape).copy()
    return meta, arrays


def _read_npz(path: Path) -> tuple[dict, dict[str, np.ndarray]]:
    """Format 1: the ``.npz`` of earlier versions."""
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        meta["params_json"] = str(z["params_json"])
        return meta, {k.removeprefix("state."): z[k] for k in z.files if k.startswith("state.")}


@dataclass(frozen=True)
class Decision:
    """Whether to resume a sensor from its checkpoint, and why (a sentence for the log and the event)."""

    resume: bool
    reason: str
    age_s: float = float("nan")  # wall-clock age of the checkpoint
    gap_s: float = float("nan")  # hub time from the checkpoint's last sample to the next sample


def decide(
    ck: Checkpoint | None,
    first_t_ns: int,
    *,
    filter: str,
    params_json: str,
    max_age_s: float,
    max_gap_s: float,
    now_wall_ns: int | None = None,
) -> Decision:
    """Resume only a state that was made by the same filter and parameters, is at most ``max_age_s``
    old (wall clock) and leaves at most ``max_gap_s`` of hub time before the next sample ``first_t_ns``."""
    if ck is None:
        return Decision(False, "no saved state")
    now = time.time_ns() if now_wall_ns is None else now_wall_ns
    age = (now - ck.wall_ns) * 1e-9
    gap = (int(first_t_ns) - ck.t_last_ns) * 1e-9
    if ck.filter.split("/")[0] != filter.split("/")[0]:
        return Decision(False, f"saved state is of filter {ck.filter!r}, this replica runs {filter!r}", age, gap)
    if json.loads(ck.params_json) != json.loads(params_json):
        return Decision(False, "saved state was made with other filter parameters", age, gap)
    if age > max_age_s:
        return Decision(False, f"saved state too old ({age:.1f} s > {max_age_s:g} s)", age, gap)
    if gap <= 0:
        return Decision(False, f"hub time went back {-gap:.3f} s since the saved state (hub restarted?)", age, gap)
    if gap > max_gap_s:
        why = f"{gap:.1f} s of samples missing since the saved state (limit {max_gap_s:g} s)"
        return Decision(False, why, age, gap)
    why = f"saved state of age {age:.1f} s, {gap * 1e3:.0f} ms of hub time before the next sample"
    return Decision(True, why, age, gap)
