"""Hub frame encoder (the write side of protocol.py), vectorised over frames.

Used by the virtual hub, the tests and the benchmark; a real hub's firmware writes the same bytes.
"""

from __future__ import annotations

import numpy as np

from imocap.core.hub.protocol import MAX_NODES, SYNC0, SYNC1, TIME_MOD, VERSION, crc16, frame_dtype


def encode_frames(
    *,
    seq: np.ndarray,
    time_us: np.ndarray,
    node_ids: np.ndarray,
    acc: np.ndarray,
    gyr: np.ndarray,
    mag: np.ndarray,
    temp: np.ndarray | None = None,
    status: np.ndarray | None = None,
    hub_id: int = 1,
) -> np.ndarray:
    """F frames of the same N nodes as a structured array of ``frame_dtype(N)`` (``.tobytes()`` is the stream).

    seq [F] (taken mod 2¹⁶), time_us [F] µs (mod 2³²), node_ids [N] 1–255, acc/gyr/mag [F, N, 3]
    int16 counts, temp [F, N] int16 counts (0 when None), status [F, N] NodeStatus bits (0 when None).
    """
    seq = np.asarray(seq, dtype=np.int64)
    F = seq.shape[0]
    node_ids = np.asarray(node_ids, dtype=np.int64)
    N = node_ids.shape[0]
    if N > MAX_NODES:
        raise ValueError(f"a hub frame holds at most {MAX_NODES} nodes, got {N}")
    if np.any((node_ids < 1) | (node_ids > 255)):
        raise ValueError(f"node ids must be 1–255, got {node_ids.tolist()}")
    out = np.zeros(F, dtype=frame_dtype(N))
    out["sync"] = (SYNC0, SYNC1)
    out["version"] = VERSION
    out["hub_id"] = hub_id
    out["seq"] = seq % (1 << 16)
    out["time_us"] = np.asarray(time_us, dtype=np.int64) % TIME_MOD
    out["n_nodes"] = N
    rec = out["records"]
    rec["node_id"] = node_ids[None, :]
    rec["status"] = 0 if status is None else np.asarray(status, dtype=np.uint8)
    for name, a in (("acc", acc), ("gyr", gyr), ("mag", mag)):
        a = np.asarray(a)
        if a.shape != (F, N, 3):
            raise ValueError(f"{name} has shape {a.shape}, expected {(F, N, 3)}")
        rec[name] = a.astype(np.int16)
    if temp is not None:
        rec["temp"] = np.asarray(temp).astype(np.int16)
    raw = out.view(np.uint8).reshape(F, out.dtype.itemsize)
    crcs = np.fromiter((crc16(row[2:-2].tobytes()) for row in raw), dtype=np.uint16, count=F)
    out["crc"] = crcs
    return out


def random_frames(frames: int, n_nodes: int, *, period_us: int = 1000, seed: int = 0) -> np.ndarray:
    """``frames`` frames of nodes 1…n_nodes with random counts (acc, gyr, mag ±4000, temp 0–999; magnetometer and
    temperature valid), one every ``period_us`` µs: the benchmarks' stream."""
    rng = np.random.default_rng(seed)
    F, N = frames, n_nodes
    return encode_frames(
        seq=np.arange(F),
        time_us=np.arange(F) * period_us,
        node_ids=np.arange(1, N + 1),
        acc=rng.integers(-4000, 4000, (F, N, 3)),
        gyr=rng.integers(-4000, 4000, (F, N, 3)),
        mag=rng.integers(-4000, 4000, (F, N, 3)),
        temp=rng.integers(0, 999, (F, N)),
        status=np.full((F, N), 3),
    )


def encode_frame(*, seq: int, time_us: int, records: np.ndarray, hub_id: int = 1) -> bytes:
    """One frame from a RECORD_DTYPE array of its node records (any length 0–16)."""
    records = np.asarray(records)
    out = np.zeros(1, dtype=frame_dtype(records.shape[0]))
    out["sync"] = (SYNC0, SYNC1)
    out["version"] = VERSION
    out["hub_id"] = hub_id
    out["seq"] = seq % (1 << 16)
    out["time_us"] = time_us % TIME_MOD
    out["n_nodes"] = records.shape[0]
    out["records"][0] = records
    b = bytearray(out.tobytes())
    b[-2:] = crc16(bytes(b[2:-2])).to_bytes(2, "little")
    return bytes(b)
