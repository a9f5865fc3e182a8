"""Protobuf payloads of the bus to and from numpy arrays.

Each array message has a dataclass here with arrays in their natural shapes (batch-first, SI
units, see docs/conventions.md) and an ``encode_*``/``decode_*`` pair; ``decode(key, payload)``
picks the decoder from the key (see :mod:`imocap.bus.keys`), which is what ``imocap echo`` uses.
Event and Status have no arrays: their protobuf classes are used as they are.

ImuBatch and OrientationBatch, the live path's messages (~100 a second per sensor), are written in array
layout 2: each array one ``bytes`` field of packed little-endian values, so that encoding and decoding are a
``tobytes`` and a ``frombuffer`` per array instead of a Python list of every value (proto/imocap/imu.proto,
docs/keys.md "Array layout"). Their decoders also read layout 0, the repeated fields of earlier writers.
"""

from __future__ import annotations

import itertools
import math
import operator
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from imocap.bus import keys, wire_scan
from imocap.bus.proto_gen import body_pb2, event_pb2, imu_pb2, orientation_pb2, pose_pb2, status_pb2

ImuBatch = imu_pb2.ImuBatch
ImuBundle = imu_pb2.ImuBundle
OrientationBatch = orientation_pb2.OrientationBatch
OrientationBundle = orientation_pb2.OrientationBundle
SegmentFrames = body_pb2.SegmentFrames
JointAngles = body_pb2.JointAngles
PoseFrame = pose_pb2.PoseFrame
Event = event_pb2.Event
Status = status_pb2.Status

N_SMPL_JOINTS = 24

#: The array layout written in ImuBatch and OrientationBatch (0: repeated fields, read only).
LAYOUT = 2


class CodecError(ValueError):
    """A payload cannot be encoded or decoded; the message says which field is wrong."""


def _arr(values, dtype, shape, what: str) -> np.ndarray:
    a = np.asarray(values, dtype=dtype)
    try:
        return a.reshape(shape)
    except ValueError:
        raise CodecError(f"{what}: {a.size} values do not make shape {shape}") from None


def _flat(a: np.ndarray | None, dtype, shape: tuple[int, ...], what: str) -> list:
    if a is None:
        return []
    a = np.asarray(a, dtype=dtype)
    if a.shape != shape:
        raise CodecError(f"{what}: shape {a.shape}, expected {shape}")
    return a.ravel().tolist()


def _le(a: np.ndarray | None, dtype: str, shape: tuple[int, ...], what: str) -> bytes:
    """``a`` as packed little-endian ``dtype`` values (layout 2); empty bytes for None."""
    if a is None:
        return b""
    a = np.asarray(a)
    if a.shape != shape:
        raise CodecError(f"{what}: shape {a.shape}, expected {shape}")
    return np.ascontiguousarray(a, dtype=dtype).tobytes()


_WIRE: dict[str, tuple[np.dtype, bool]] = {}  # layout-2 dtype string → (its dtype, whether it is native order)


def _from_le(data: bytes, dtype: str, shape: tuple[int, ...], what: str) -> np.ndarray:
    """A writable array of ``shape`` from packed little-endian ``dtype`` bytes (layout 2)."""
    wire = _WIRE.get(dtype)
    if wire is None:
        dt = np.dtype(dtype)
        wire = _WIRE[dtype] = (dt, dt == dt.newbyteorder("="))
    dt, native = wire
    n = math.prod(shape)
    if len(data) != n * dt.itemsize:
        raise CodecError(f"{what}: {len(data)} bytes do not make shape {shape} of {dt.itemsize}-byte values")
    a = np.frombuffer(data, dtype=dt, count=n)
    return (a.copy() if native else a.astype(dt.newbyteorder("="))).reshape(shape)


def _check_layout(m, what: str) -> None:
    if m.layout not in (0, LAYOUT):
        raise CodecError(f"{what}: array layout {m.layout} is newer than this version reads (0 and {LAYOUT})")


def _n_le(data: bytes, what: str) -> int:
    """T from a packed int64 time field."""
    if len(data) % 8:
        raise CodecError(f"{what}: {len(data)} bytes are not whole int64 values")
    return len(data) // 8


@dataclass
class ImuSamples:
    """T samples of one sensor (ImuBatch). Shapes: t_ns, rx_ns, seq, temp, status [T]; acc, gyr, mag [T, 3]."""

    subject: str
    sensor: str
    t_ns: np.ndarray  # int64 ns, hub time
    acc: np.ndarray  # m/s², specific force, sensor frame
    gyr: np.ndarray  # rad/s
    mag: np.ndarray  # µT, NaN where absent
    temp: np.ndarray | None = None  # °C, NaN where absent
    status: np.ndarray | None = None  # uint32 hub node status bits
    rx_ns: np.ndarray | None = None  # int64 ns, host wall clock at receive
    seq: np.ndarray | None = None  # uint64 hub frame sequence, unwrapped
    node_id: int = 0
    hub_id: int = 0
    part: str = ""
    calibrated: bool = False

    def __len__(self) -> int:
        return len(self.t_ns)


def encode_imu(s: ImuSamples) -> bytes:
    return _imu_message(s).SerializeToString()


def _imu_message(s: ImuSamples) -> ImuBatch:
    T = len(s)
    return ImuBatch(
        subject=s.subject,
        sensor=s.sensor,
        node_id=s.node_id,
        hub_id=s.hub_id,
        part=s.part,
        calibrated=s.calibrated,
        layout=LAYOUT,
        t_ns_le=_le(s.t_ns, "<i8", (T,), "ImuBatch.t_ns"),
        rx_ns_le=_le(s.rx_ns, "<i8", (T,), "ImuBatch.rx_ns"),
        seq_le=_le(s.seq, "<u8", (T,), "ImuBatch.seq"),
        acc_le=_le(s.acc, "<f8", (T, 3), "ImuBatch.acc"),
        gyr_le=_le(s.gyr, "<f8", (T, 3), "ImuBatch.gyr"),
        mag_le=_le(s.mag, "<f8", (T, 3), "ImuBatch.mag"),
        temp_le=_le(s.temp, "<f8", (T,), "ImuBatch.temp"),
        status_le=_le(s.status, "<u4", (T,), "ImuBatch.status"),
    )


def decode_imu(payload: bytes, *, extras: bool = True) -> ImuSamples:
    """An ImuBatch payload as ImuSamples; ``extras=False`` leaves temp, status and seq out (None), for readers
    that fuse only the motion signals (each array decoded is ~2 µs of a 10-sample message's ~20)."""
    return _imu_samples(ImuBatch.FromString(bytes(payload)), extras)


def encode_imu_bundle(subject: str, batches: list[ImuSamples]) -> bytes:
    """One ImuBundle of ``subject``: ``batches`` (of its sensors, in order) as the per-sensor key would carry them."""
    return ImuBundle(subject=subject, batches=[_imu_message(b) for b in batches]).SerializeToString()


def decode_imu_bundle(payload: bytes, *, extras: bool = True) -> list[ImuSamples]:
    """An ImuBundle payload as its batches, in order (``extras`` as in :func:`decode_imu`).

    When every batch is in layout 2 with all its arrays present and whole (what ingest writes), each array is
    decoded once for the whole bundle and each batch's arrays are views of its rows (about half the CPU of
    decoding batch by batch); otherwise batch by batch, which also says what is wrong. The protobuf runtime
    reads it: the compiled scan of :func:`decode_imu_columns` is for the fusion service's live path, and
    would cost every other reader (``imocap echo``, the store, tests) its load at start-up."""
    got = _imu_by_runtime(payload, extras)
    return got.samples() if isinstance(got, ImuColumns) else got


def decode_imu_columns(payload: bytes, *, extras: bool = True) -> ImuColumns | list[ImuSamples]:
    """An ImuBundle payload as :class:`ImuColumns` when it can be decoded joined (see
    :func:`decode_imu_bundle`), else as its batches one by one.

    A live bundle is read by one compiled scan of its bytes (imocap.bus.wire_scan, about half the CPU of the
    protobuf runtime: bench/bundle_codec_cost.py); anything the scan does not take (layout 0, a missing or
    short array, damage) is decoded by the protobuf runtime, which gives the same columns or says what is
    wrong."""
    scanned = _imu_scanned(payload, _JOINED_ALL if extras else _JOINED_FUSED)
    return scanned if scanned is not None else _imu_by_runtime(payload, extras)


def _imu_by_runtime(payload: bytes, extras: bool) -> ImuColumns | list[ImuSamples]:
    """The protobuf runtime's decode of an ImuBundle: joined when it can be, else batch by batch."""
    batches = ImuBundle.FromString(bytes(payload)).batches
    joined = _imu_joined(batches, _JOINED_ALL if extras else _JOINED_FUSED)
    return joined if joined is not None else [_imu_samples(b, extras) for b in batches]


class ImuColumns:
    """A bundle's B batches as one array per field: ``columns[f]`` [N, ...] (N = sum(counts)), batch i's
    ``counts[i]`` rows from ``starts[i]``, of sensor ``sensors[i]``; ``meta[i]`` its scalar fields (ImuSamples'
    names, read from the batch messages when first asked for)."""

    def __init__(
        self, columns: dict[str, np.ndarray], counts: list[int], sensors: tuple[str, ...], messages: Callable
    ) -> None:
        self.columns, self.counts, self.sensors = columns, counts, sensors
        self.starts = [0, *itertools.accumulate(counts)][:-1]
        self._messages = messages  # () → the batch messages (protobuf), for meta
        self._meta: list[dict[str, Any]] | None = None

    def __len__(self) -> int:
        return len(self.counts)

    @property
    def meta(self) -> list[dict[str, Any]]:
        if self._meta is None:
            self._meta = [
                dict(subject=b.subject, sensor=b.sensor, node_id=b.node_id, hub_id=b.hub_id, part=b.part,
                     calibrated=b.calibrated)
                for b in self._messages()
            ]  # fmt: skip
        return self._meta

    def sample(self, i: int) -> ImuSamples:
        """Batch i, its arrays views of the columns."""
        a, n = self.starts[i], self.counts[i]
        return ImuSamples(**self.meta[i], **{f: c[a : a + n] for f, c in self.columns.items()})

    def samples(self) -> list[ImuSamples]:
        return [self.sample(i) for i in range(len(self.counts))]


#: ImuBatch's packed arrays for a joined decode: (name, its ``_le`` field's getter, wire dtype, shape of one
#: sample, bytes a sample), from PACKED; the ones fusion needs, then all.
_SAMPLE_SHAPE = {"acc": (3,), "gyr": (3,), "mag": (3,)}


def _joined_fields(names: tuple[str, ...]) -> tuple:
    out = []
    for f in names:
        dt, one = PACKED["ImuBatch"][f], _SAMPLE_SHAPE.get(f, ())
        out.append((f, operator.attrgetter(f + "_le"), dt, one, np.dtype(dt).itemsize * math.prod(one)))
    return tuple(out)


def _imu_joined(batches, fields) -> ImuColumns | None:
    """``batches`` decoded with one array per field for all of them, or None unless each is layout 2 with every
    one of ``fields`` present and exactly as long as its times say."""
    checks = [(get, size) for _, get, _, _, size in fields]
    counts = []
    for b in batches:
        nbytes = len(b.t_ns_le)
        n = nbytes // 8
        if b.layout != LAYOUT or nbytes % 8:
            return None
        for get, size in checks:
            if len(get(b)) != n * size:
                return None
        counts.append(n)
    N = sum(counts)
    cols = {f: _from_le(b"".join(map(get, batches)), dt, (N, *one), "ImuBatch." + f) for f, get, dt, one, _ in fields}
    return ImuColumns(cols, counts, tuple(b.sensor for b in batches), lambda: batches)


_IMU_NUMBERS = {f.name: f.number for f in ImuBatch.DESCRIPTOR.fields}
_IMU_REPEATED = np.array([f.number for f in ImuBatch.DESCRIPTOR.fields if f.is_repeated])  # layout 0's arrays
_IMU_STRINGS = np.array([f.number for f in ImuBatch.DESCRIPTOR.fields if f.type == f.TYPE_STRING])
_SCAN_FIELDS: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}  # fields → their numbers and sizes (t_ns first)
_SENSOR_NAMES: dict[bytes, tuple[str, ...]] = {}  # a bundle's joined sensor names and lengths → its sensors


def _imu_scanned(payload: bytes, fields) -> ImuColumns | None:
    """:func:`_imu_joined` of a payload read by the compiled scan (imocap.bus.wire_scan), or None when the scan
    or its checks do not take it (the protobuf runtime decides then)."""
    plan = _SCAN_FIELDS.get(fields)
    if plan is None:
        plan = _SCAN_FIELDS[fields] = (
            np.array([_IMU_NUMBERS[f + "_le"] for f, *_ in fields]), np.array([f[-1] for f in fields])
        )  # fmt: skip
    got = wire_scan.packed_columns(
        payload, *plan, name=_IMU_NUMBERS["sensor"], layout=(_IMU_NUMBERS["layout"], LAYOUT), repeated=_IMU_REPEATED,
        strings=_IMU_STRINGS,
    )  # fmt: skip
    if got is None or len(got.counts) < 2:
        return None
    names = got.names + got.name_len.tobytes()  # the names and where they end: no two lists share a key
    sensors = _SENSOR_NAMES.get(names)
    if sensors is None:
        try:
            cuts = [0, *np.cumsum(got.name_len).tolist()]
            sensors = tuple(got.names[a:b].decode() for a, b in zip(cuts[:-1], cuts[1:], strict=True))
        except UnicodeDecodeError:
            return None
        if len(_SENSOR_NAMES) > 1000:
            _SENSOR_NAMES.clear()
        _SENSOR_NAMES[names] = sensors
    counts = got.counts.tolist()
    N = sum(counts)
    cols = {f: data.view(dt).reshape(N, *one) for data, (f, _, dt, one, _) in zip(got.fields, fields, strict=True)}
    return ImuColumns(cols, counts, sensors, lambda: ImuBundle.FromString(bytes(payload)).batches)


def warm_up_scan() -> None:
    """Load (or, in a fresh environment, compile: ~8 s of CPU) the compiled bundle scan, so that the first live
    bundle does not wait for it."""
    one = dict(t_ns=np.zeros(1, np.int64), rx_ns=np.zeros(1, np.int64), acc=np.zeros((1, 3)), gyr=np.zeros((1, 3)),
               mag=np.zeros((1, 3)))  # fmt: skip
    bundle = encode_imu_bundle("warm/up", [ImuSamples("warm/up", s, **one) for s in ("a", "b")])
    if not isinstance(decode_imu_columns(bundle, extras=False), ImuColumns):
        raise RuntimeError("codec: the bundle scan did not take a well-formed bundle")


def _imu_samples(m: ImuBatch, extras: bool) -> ImuSamples:
    _check_layout(m, "ImuBatch")
    if m.layout == LAYOUT:
        T = _n_le(m.t_ns_le, "ImuBatch.t_ns")
        arrays = dict(
            t_ns=_from_le(m.t_ns_le, "<i8", (T,), "ImuBatch.t_ns"),
            acc=_from_le(m.acc_le, "<f8", (T, 3), "ImuBatch.acc"),
            gyr=_from_le(m.gyr_le, "<f8", (T, 3), "ImuBatch.gyr"),
            mag=_from_le(m.mag_le, "<f8", (T, 3), "ImuBatch.mag") if m.mag_le else np.full((T, 3), np.nan),
            rx_ns=_from_le(m.rx_ns_le, "<i8", (T,), "ImuBatch.rx_ns") if m.rx_ns_le else None,
        )
        if extras:
            arrays.update(
                temp=_from_le(m.temp_le, "<f8", (T,), "ImuBatch.temp") if m.temp_le else np.full(T, np.nan),
                status=_from_le(m.status_le, "<u4", (T,), "ImuBatch.status") if m.status_le else np.zeros(T, np.uint32),
                seq=_from_le(m.seq_le, "<u8", (T,), "ImuBatch.seq") if m.seq_le else None,
            )
    else:
        T = len(m.t_ns)
        arrays = dict(
            t_ns=np.array(m.t_ns, dtype=np.int64),
            acc=_arr(m.acc, float, (T, 3), "ImuBatch.acc"),
            gyr=_arr(m.gyr, float, (T, 3), "ImuBatch.gyr"),
            mag=_arr(m.mag, float, (T, 3), "ImuBatch.mag") if len(m.mag) else np.full((T, 3), np.nan),
            temp=_arr(m.temp, float, (T,), "ImuBatch.temp") if len(m.temp) else np.full(T, np.nan),
            status=_arr(m.status, np.uint32, (T,), "ImuBatch.status") if len(m.status) else np.zeros(T, np.uint32),
            rx_ns=_arr(m.rx_ns, np.int64, (T,), "ImuBatch.rx_ns") if len(m.rx_ns) else None,
            seq=_arr(m.seq, np.uint64, (T,), "ImuBatch.seq") if len(m.seq) else None,
        )
    return ImuSamples(
        subject=m.subject,
        sensor=m.sensor,
        node_id=m.node_id,
        hub_id=m.hub_id,
        part=m.part,
        calibrated=m.calibrated,
        **arrays,
    )


@dataclass
class Orientations:
    """T orientations of one sensor (OrientationBatch).

    q_world_from_sensor [T, 4] [w, x, y, z]; cov [T, 3, 3] rad²; gyr_bias [T, 3] rad/s; flags [T].
    """

    subject: str
    sensor: str
    t_ns: np.ndarray
    q_world_from_sensor: np.ndarray
    cov: np.ndarray | None = None
    gyr_bias: np.ndarray | None = None
    flags: np.ndarray | None = None
    rx_ns: np.ndarray | None = None
    filter: str = ""

    def __len__(self) -> int:
        return len(self.t_ns)


def encode_orientation(o: Orientations) -> bytes:
    return _orientation_message(o).SerializeToString()


def encode_orientation_bundle(subject: str, batches: list[Orientations]) -> bytes:
    """One OrientationBundle of ``subject`` (the answer to an ImuBundle): ``batches`` in order."""
    return OrientationBundle(subject=subject, batches=[_orientation_message(o) for o in batches]).SerializeToString()


def _orientation_message(o: Orientations) -> OrientationBatch:
    T = len(o)
    return OrientationBatch(
        subject=o.subject,
        sensor=o.sensor,
        filter=o.filter,
        layout=LAYOUT,
        t_ns_le=_le(o.t_ns, "<i8", (T,), "OrientationBatch.t_ns"),
        q_world_from_sensor_le=_le(o.q_world_from_sensor, "<f8", (T, 4), "OrientationBatch.q_world_from_sensor"),
        cov_le=_le(o.cov, "<f8", (T, 3, 3), "OrientationBatch.cov"),
        gyr_bias_le=_le(o.gyr_bias, "<f8", (T, 3), "OrientationBatch.gyr_bias"),
        flags_le=_le(o.flags, "<u4", (T,), "OrientationBatch.flags"),
        rx_ns_le=_le(o.rx_ns, "<i8", (T,), "OrientationBatch.rx_ns"),
    )


def decode_orientation(payload: bytes) -> Orientations:
    return _orientations(OrientationBatch.FromString(bytes(payload)))


def decode_orientation_bundle(payload: bytes) -> list[Orientations]:
    """An OrientationBundle payload as its batches, in order."""
    return [_orientations(b) for b in OrientationBundle.FromString(bytes(payload)).batches]


def _orientations(m: OrientationBatch) -> Orientations:
    _check_layout(m, "OrientationBatch")
    w = "OrientationBatch."
    if m.layout == LAYOUT:
        T = _n_le(m.t_ns_le, w + "t_ns")
        arrays = dict(
            t_ns=_from_le(m.t_ns_le, "<i8", (T,), w + "t_ns"),
            q_world_from_sensor=_from_le(m.q_world_from_sensor_le, "<f8", (T, 4), w + "q_world_from_sensor"),
            cov=_from_le(m.cov_le, "<f8", (T, 3, 3), w + "cov") if m.cov_le else None,
            gyr_bias=_from_le(m.gyr_bias_le, "<f8", (T, 3), w + "gyr_bias") if m.gyr_bias_le else None,
            flags=_from_le(m.flags_le, "<u4", (T,), w + "flags") if m.flags_le else np.zeros(T, np.uint32),
            rx_ns=_from_le(m.rx_ns_le, "<i8", (T,), w + "rx_ns") if m.rx_ns_le else None,
        )
    else:
        T = len(m.t_ns)
        arrays = dict(
            t_ns=np.array(m.t_ns, dtype=np.int64),
            q_world_from_sensor=_arr(m.q_world_from_sensor, float, (T, 4), w + "q_world_from_sensor"),
            cov=_arr(m.cov, float, (T, 3, 3), w + "cov") if len(m.cov) else None,
            gyr_bias=_arr(m.gyr_bias, float, (T, 3), w + "gyr_bias") if len(m.gyr_bias) else None,
            flags=_arr(m.flags, np.uint32, (T,), w + "flags") if len(m.flags) else np.zeros(T, np.uint32),
            rx_ns=_arr(m.rx_ns, np.int64, (T,), w + "rx_ns") if len(m.rx_ns) else None,
        )
    return Orientations(subject=m.subject, sensor=m.sensor, filter=m.filter, **arrays)


def first_hub_time(msg) -> int | None:
    """Hub time of the first sample of an ImuBatch or OrientationBatch protobuf message (either layout), or None
    when it has no samples (the store stamps a batch with it)."""
    if getattr(msg, "layout", 0) == LAYOUT:
        return int(np.frombuffer(msg.t_ns_le[:8], "<i8")[0]) if len(msg.t_ns_le) >= 8 else None
    return int(msg.t_ns[0]) if len(msg.t_ns) else None


@dataclass
class Segments:
    """T frames of K body segments (SegmentFrames): q_world_from_segment [T, K, 4]; sigma, stale [T, K]."""

    subject: str
    segments: list[str]
    t_ns: np.ndarray
    q_world_from_segment: np.ndarray
    sigma: np.ndarray | None = None  # rad
    stale: np.ndarray | None = None  # bool
    sensors: list[str] = field(default_factory=list)
    rx_ns: np.ndarray | None = None  # [T] int64 ns, receive time of the newest raw sample in each frame
    calibration: str = ""  # id of the anatomical calibration applied
    mag_disturbed: np.ndarray | None = None  # [T, K] bool, fusion flagged the sensor's magnetometer disturbed

    def __len__(self) -> int:
        return len(self.t_ns)


def encode_segments(s: Segments) -> bytes:
    T, K = len(s), len(s.segments)
    return SegmentFrames(
        subject=s.subject,
        segments=list(s.segments),
        sensors=list(s.sensors),
        t_ns=_flat(s.t_ns, np.int64, (T,), "SegmentFrames.t_ns"),
        q_world_from_segment=_flat(s.q_world_from_segment, float, (T, K, 4), "SegmentFrames.q_world_from_segment"),
        sigma=_flat(s.sigma, float, (T, K), "SegmentFrames.sigma"),
        stale=_flat(s.stale, bool, (T, K), "SegmentFrames.stale"),
        rx_ns=_flat(s.rx_ns, np.int64, (T,), "SegmentFrames.rx_ns"),
        calibration=s.calibration,
        mag_disturbed=_flat(s.mag_disturbed, bool, (T, K), "SegmentFrames.mag_disturbed"),
    ).SerializeToString()


def decode_segments(payload: bytes) -> Segments:
    m = SegmentFrames.FromString(bytes(payload))
    T, K = len(m.t_ns), len(m.segments)
    return Segments(
        subject=m.subject,
        segments=list(m.segments),
        sensors=list(m.sensors),
        t_ns=np.array(m.t_ns, dtype=np.int64),
        q_world_from_segment=_arr(m.q_world_from_segment, float, (T, K, 4), "SegmentFrames.q_world_from_segment"),
        sigma=_arr(m.sigma, float, (T, K), "SegmentFrames.sigma") if len(m.sigma) else None,
        stale=_arr(m.stale, bool, (T, K), "SegmentFrames.stale") if len(m.stale) else np.zeros((T, K), bool),
        rx_ns=_arr(m.rx_ns, np.int64, (T,), "SegmentFrames.rx_ns") if len(m.rx_ns) else None,
        calibration=m.calibration,
        mag_disturbed=_arr(m.mag_disturbed, bool, (T, K), "SegmentFrames.mag_disturbed")
        if len(m.mag_disturbed)
        else None,
    )


@dataclass
class Joints:
    """T frames of J joint angles (JointAngles): angles, sigma [T, J, 3] rad in each joint's sequence."""

    subject: str
    joints: list[str]
    sequences: list[str]
    t_ns: np.ndarray
    angles: np.ndarray
    sigma: np.ndarray | None = None
    convention: str = "ISB"

    def __len__(self) -> int:
        return len(self.t_ns)


def encode_joints(j: Joints) -> bytes:
    T, J = len(j), len(j.joints)
    if len(j.sequences) != J:
        raise CodecError(f"JointAngles.sequences: {len(j.sequences)} sequences for {J} joints")
    return JointAngles(
        subject=j.subject,
        joints=list(j.joints),
        sequences=list(j.sequences),
        convention=j.convention,
        t_ns=_flat(j.t_ns, np.int64, (T,), "JointAngles.t_ns"),
        angles=_flat(j.angles, float, (T, J, 3), "JointAngles.angles"),
        sigma=_flat(j.sigma, float, (T, J, 3), "JointAngles.sigma"),
    ).SerializeToString()


def decode_joints(payload: bytes) -> Joints:
    m = JointAngles.FromString(bytes(payload))
    T, J = len(m.t_ns), len(m.joints)
    return Joints(
        subject=m.subject,
        joints=list(m.joints),
        sequences=list(m.sequences),
        convention=m.convention,
        t_ns=np.array(m.t_ns, dtype=np.int64),
        angles=_arr(m.angles, float, (T, J, 3), "JointAngles.angles"),
        sigma=_arr(m.sigma, float, (T, J, 3), "JointAngles.sigma") if len(m.sigma) else None,
    )


@dataclass
class Pose:
    """One full-body pose (PoseFrame): joint_rotvec, sigma_* [24, 3] rad; root_position [3] m or None;
    uncertain_joints: bit j set where joint j's total σ exceeds the pose service's threshold;
    implausible_joints: bit j set where joint j is outside its learned range (imocap.core.limits)."""

    subject: str
    t_ns: int
    joint_rotvec: np.ndarray
    sigma_aleatoric: np.ndarray | None = None
    sigma_epistemic: np.ndarray | None = None
    mode: str = ""
    model_id: str = ""
    latency_ns: int = 0
    flags: int = 0
    root_position: np.ndarray | None = None
    uncertain_joints: int = 0
    implausible_joints: int = 0


def encode_pose(p: Pose) -> bytes:
    J = (N_SMPL_JOINTS, 3)
    return PoseFrame(
        subject=p.subject,
        t_ns=int(p.t_ns),
        joint_rotvec=_flat(p.joint_rotvec, float, J, "PoseFrame.joint_rotvec"),
        sigma_aleatoric=_flat(p.sigma_aleatoric, float, J, "PoseFrame.sigma_aleatoric"),
        sigma_epistemic=_flat(p.sigma_epistemic, float, J, "PoseFrame.sigma_epistemic"),
        mode=p.mode,
        model_id=p.model_id,
        latency_ns=int(p.latency_ns),
        flags=int(p.flags),
        root_position=_flat(p.root_position, float, (3,), "PoseFrame.root_position"),
        uncertain_joints=int(p.uncertain_joints),
        implausible_joints=int(p.implausible_joints),
    ).SerializeToString()


def decode_pose(payload: bytes) -> Pose:
    m = PoseFrame.FromString(bytes(payload))
    J = (N_SMPL_JOINTS, 3)
    return Pose(
        subject=m.subject,
        t_ns=m.t_ns,
        joint_rotvec=_arr(m.joint_rotvec, float, J, "PoseFrame.joint_rotvec"),
        sigma_aleatoric=_arr(m.sigma_aleatoric, float, J, "PoseFrame.sigma_aleatoric") if m.sigma_aleatoric else None,
        sigma_epistemic=_arr(m.sigma_epistemic, float, J, "PoseFrame.sigma_epistemic") if m.sigma_epistemic else None,
        mode=m.mode,
        model_id=m.model_id,
        latency_ns=m.latency_ns,
        flags=m.flags,
        root_position=_arr(m.root_position, float, (3,), "PoseFrame.root_position") if m.root_position else None,
        uncertain_joints=m.uncertain_joints,
        implausible_joints=m.implausible_joints,
    )


def encode_event(e: Event) -> bytes:
    return e.SerializeToString()


def decode_event(payload: bytes) -> Event:
    return Event.FromString(bytes(payload))


def encode_status(s: Status) -> bytes:
    return s.SerializeToString()


def decode_status(payload: bytes) -> Status:
    return Status.FromString(bytes(payload))


#: message name → (decoder, protobuf class); the key table names the message of each key.
DECODERS: dict[str, tuple[Callable[[bytes], Any], Any]] = {
    "ImuBatch": (decode_imu, ImuBatch),
    "OrientationBatch": (decode_orientation, OrientationBatch),
    "ImuBundle": (decode_imu_bundle, ImuBundle),
    "OrientationBundle": (decode_orientation_bundle, OrientationBundle),
    "SegmentFrames": (decode_segments, SegmentFrames),
    "JointAngles": (decode_joints, JointAngles),
    "PoseFrame": (decode_pose, PoseFrame),
    "Event": (decode_event, Event),
    "Status": (decode_status, Status),
}

_ENCODERS: dict[type, Callable[[Any], bytes]] = {
    ImuSamples: encode_imu,
    Orientations: encode_orientation,
    Segments: encode_segments,
    Joints: encode_joints,
    Pose: encode_pose,
}


def encode(obj: Any) -> bytes:
    """Encode any of the dataclasses above, or a protobuf message, to bytes."""
    enc = _ENCODERS.get(type(obj))
    if enc is not None:
        return enc(obj)
    if hasattr(obj, "SerializeToString"):
        return obj.SerializeToString()
    raise CodecError(f"cannot encode {type(obj).__name__}: not a bus message")


def decode(key: str, payload: bytes) -> Any:
    """Decode a payload by its key: a dataclass for array messages, the protobuf message otherwise.

    Raises CodecError for keys that carry no message of ours or payloads that do not parse.
    """
    name = keys.message_for_key(str(key))
    if name is None:
        raise CodecError(f"no message is defined for key {key!r} (see docs/keys.md)")
    decoder, _ = DECODERS[name]
    try:
        return decoder(payload)
    except CodecError:
        raise
    except Exception as e:  # protobuf's DecodeError and friends
        raise CodecError(f"{key}: payload is not a valid {name} ({e})") from e


#: The packed (layout 2) arrays of each message: field name without ``_le`` → little-endian dtype.
PACKED: dict[str, dict[str, str]] = {
    "ImuBatch": {
        "t_ns": "<i8", "rx_ns": "<i8", "seq": "<u8", "acc": "<f8", "gyr": "<f8", "mag": "<f8", "temp": "<f8",
        "status": "<u4",
    },
    "OrientationBatch": {
        "t_ns": "<i8", "q_world_from_sensor": "<f8", "cov": "<f8", "gyr_bias": "<f8", "flags": "<u4", "rx_ns": "<i8",
    },
}  # fmt: skip


def decode_message(key: str, payload: bytes) -> Any:
    """The protobuf message for a key (no numpy conversion), for text printing: packed arrays (layout 2) are
    turned into the repeated fields of layout 0, so that text and JSON show the values."""
    name = keys.message_for_key(str(key))
    if name is None:
        raise CodecError(f"no message is defined for key {key!r} (see docs/keys.md)")
    cls = DECODERS[name][1]
    try:
        m = cls.FromString(bytes(payload))
        for batch, batch_name in _batches(m, name):
            if batch_name in PACKED and batch.layout == LAYOUT:
                for f, dtype in PACKED[batch_name].items():
                    data = getattr(batch, f + "_le")
                    getattr(batch, f).extend(np.frombuffer(data, dtype=dtype).tolist())
                    batch.ClearField(f + "_le")
                batch.layout = 0
        return m
    except Exception as e:
        raise CodecError(f"{key}: payload is not a valid {name} ({e})") from e


_BUNDLED = {keys.KIND[b].message: keys.KIND[one].message for b, one in keys.BUNDLED.items()}  # bundle → batch
_JOINED_FUSED = _joined_fields(("t_ns", "acc", "gyr", "mag", "rx_ns"))
_JOINED_ALL = _JOINED_FUSED + _joined_fields(("temp", "status", "seq"))


def _batches(m, name: str) -> list[tuple[Any, str]]:
    """The array messages in ``m``: itself, or a bundle's batches, each with its message name."""
    if name in _BUNDLED:
        return [(b, _BUNDLED[name]) for b in m.batches]
    return [(m, name)]
