"""CPU of writing and reading one live ImuBundle (12 sensors × 10 samples), each way the code has.

    .venv/bin/python bench/bundle_codec_cost.py      # ~10 s

Write: the protobuf runtime (``codec.encode_imu_bundle``, an object per batch) against the bundle written from
columns (``imocap.bus.columns.encode_bundle``, what ingest does). Read, the fields fusion needs: the protobuf
runtime joined (``codec._imu_by_runtime``) against the compiled scan (``codec.decode_imu_columns``, what
fusion does). Both of each pair give the same bytes / arrays (tests/bus/test_columns.py, test_wire_scan.py).
"""

from __future__ import annotations

import time

import numpy as np

from imocap.bus import codec
from imocap.bus.columns import encode_bundle, imu_head

SENSORS, SAMPLES = 12, 10


def _cpu_us(fn, n: int = 3000) -> float:
    fn()
    t0 = time.process_time()
    for _ in range(n):
        fn()
    return (time.process_time() - t0) / n * 1e6


def main() -> int:
    rng = np.random.default_rng(0)
    t = np.arange(SAMPLES, dtype=np.int64)
    batches = [
        codec.ImuSamples(
            subject="bench/s01", sensor=f"sensor_{i:02d}", t_ns=t, rx_ns=t, seq=t.astype(np.uint64),
            acc=rng.normal(size=(SAMPLES, 3)), gyr=rng.normal(size=(SAMPLES, 3)), mag=rng.normal(size=(SAMPLES, 3)),
            temp=rng.normal(size=SAMPLES), status=np.zeros(SAMPLES, np.uint32), node_id=i + 1, hub_id=1, part="icm",
        )
        for i in range(SENSORS)
    ]  # fmt: skip
    heads = [imu_head(b.subject, b.sensor, node_id=b.node_id, hub_id=1, part=b.part) for b in batches]
    cols = {f: np.concatenate([getattr(b, f) for b in batches]) for f in codec.PACKED["ImuBatch"]}
    counts = [SAMPLES] * SENSORS
    payload = codec.encode_imu_bundle("bench/s01", batches)
    assert encode_bundle("ImuBatch", "bench/s01", heads, counts, cols) == payload
    for r in range(2):  # interleaved, twice
        w_pb = _cpu_us(lambda: codec.encode_imu_bundle("bench/s01", batches))
        w_col = _cpu_us(lambda: encode_bundle("ImuBatch", "bench/s01", heads, counts, cols))
        r_pb = _cpu_us(lambda: codec._imu_by_runtime(payload, False))
        r_scan = _cpu_us(lambda: codec.decode_imu_columns(payload, extras=False))
        print(f"round {r + 1}: write protobuf {w_pb:.1f} / columns {w_col:.1f} us ({w_col / w_pb:.2f}x); "
              f"read protobuf {r_pb:.1f} / scan {r_scan:.1f} us ({r_scan / r_pb:.2f}x)")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
