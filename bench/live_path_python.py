"""The live path's Python work per sensor-sample, in this process and without the bus.

    .venv/bin/python bench/live_path_python.py                 # ~30 s: ingest and fusion, 12 sensors at 1 kHz
    .venv/bin/python bench/live_path_python.py --tree /tmp/old # the same on another checkout (A/B)
    .venv/bin/python bench/live_path_python.py --only ingest   # one service (fusion's warm-up compile left out)
    .venv/bin/python /tmp/old/bench/live_path_python.py       # a checkout before Resume.for_config: its own bench

bench/live_path_bench.py measures the services as processes on a real bus; this splits the part that is
ours from the bus's (the put and the delivery, which that bench's thread figures and docs/benchmarks.md
give). CPU time (process time) per sensor-sample:

- ingest: 12 nodes' hub frames arriving one per 1-ms read, decoded per batch of reads (HubDecoder.feed_reads),
  the pipeline's scaling and batching and the tick's bundle, as the service runs them (IngestPipeline.batches
  and its writer's bundles; on trees before them, IngestPipeline.process and encode_imu_bundle or encode_imu);
- fusion: the service's receive callback (Fusion._on_raw) on 12 sensors' 10-sample ImuBatch payloads, then
  one tick (Fusion._process: bank step, OrientationBatch encode). Its publishers are stand-ins that drop
  the payload, so the put is not counted; no checkpoints are written.
"""

from __future__ import annotations

import argparse
import sys
import time
import types
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


sys.path.insert(0, str(Path(__file__).resolve().parent))
from procs import tree_from_argv  # noqa: E402

sys.path.insert(0, str(tree_from_argv(sys.argv, ROOT)))

import numpy as np  # noqa: E402

NODES, RATE_HZ, BATCH = 12, 1000, 10


def hub_stream(frames: int, nodes: int = NODES, seed: int = 0) -> tuple[bytes, int]:
    """``frames`` hub frames of ``nodes`` nodes (random counts) and the size of one frame, bytes."""
    from imocap.core.hub.frame import random_frames

    a = random_frames(frames, nodes, period_us=1_000_000 // RATE_HZ, seed=seed)
    return a.tobytes(), a.itemsize


def ingest_cost(frames: int, pause_s: float = 0.0) -> dict[str, float]:
    """µs of CPU per sensor-sample: decode, pipeline, encode (``pause_s``: sleep before each tick, not timed, as
    the service sleeps between reads: what cold caches add)."""
    from imocap.bus import codec
    from imocap.core.hub.decoder import HubDecoder
    from imocap.core.hub.parts import part_model
    from services.ingest.config import IngestConfig, NodeConfig
    from services.ingest.pipeline import IngestPipeline

    data, size = hub_stream(frames)
    nodes = {
        i: NodeConfig(node_id=i, subject="bench/s01", site="bench", sensor=f"n{i}", part=part_model())
        for i in range(1, NODES + 1)
    }
    decoder, pipeline = HubDecoder(), IngestPipeline(IngestConfig(nodes=nodes, port="bench"))
    columns = hasattr(pipeline, "batches")  # trees after the ingest fast path (services/ingest/batches.py)
    spent = {"decode": 0.0, "pipeline": 0.0, "encode": 0.0}
    rx = time.time_ns()
    for f0 in range(0, frames, BATCH):
        reads = [(data[(f0 + j) * size : (f0 + j + 1) * size], rx + (f0 + j) * 1_000_000) for j in range(BATCH)]
        if pause_s:
            time.sleep(pause_s)
        c0 = time.process_time()
        decoded = decoder.feed_reads(reads)
        c1 = time.process_time()
        if columns:  # what the service runs: the batches as columns, one bundle per subject from them
            batches = pipeline.batches(decoded)
            c2 = time.process_time()
            pipeline.writer.bundles(batches)
        else:
            batches = pipeline.process(decoded)
            c2 = time.process_time()
            if hasattr(codec, "encode_imu_bundle"):  # trees after issue 14's bundles
                codec.encode_imu_bundle("bench/s01", batches)
            else:
                for b in batches:
                    codec.encode_imu(b)
        c3 = time.process_time()
        spent["decode"] += c1 - c0
        spent["pipeline"] += c2 - c1
        spent["encode"] += c3 - c2
    return {k: v / (frames * NODES) * 1e6 for k, v in spent.items()}


class _DropPublisher:
    def put(self, payload: bytes) -> None:
        pass


class _Service:
    """What Fusion._on_raw and _process use of a bus service: counters, error, events."""

    def __init__(self) -> None:
        from imocap.bus.service import Counters

        self.counters = Counters()
        self.stopping = False
        self.session = None

    def error(self, message: str) -> None:
        print(message, file=sys.stderr)

    def publish_event(self, *args, **kwargs) -> None:
        pass


def _message(key: str, payload: bytes) -> types.SimpleNamespace:
    """A received sample as the callback sees it (key_expr, payload.to_bytes())."""
    return types.SimpleNamespace(key_expr=key, payload=types.SimpleNamespace(to_bytes=lambda p=payload: p))


def _raw_samples(ticks: int) -> list[list[types.SimpleNamespace]]:
    """Per tick, the 12 sensors' raw as the callback sees it: one bundle (trees after issue 14's bundles), or
    one message per sensor."""
    from imocap.bus import codec, keys
    from imocap.bus.codec import ImuSamples

    rng = np.random.default_rng(0)
    out = []
    for t in range(ticks):
        tt = ((np.arange(BATCH) + t * BATCH) * (1_000_000_000 // RATE_HZ)).astype(np.int64)
        row = []
        for s in range(NODES):
            b = ImuSamples(
                subject="bench/s01", sensor=f"n{s}", t_ns=tt, rx_ns=tt,
                acc=rng.normal(0, 0.1, (BATCH, 3)) + [0, 0, 9.81], gyr=rng.normal(0, 0.01, (BATCH, 3)),
                mag=rng.normal(0, 0.1, (BATCH, 3)) + [20, 0, -40], temp=np.full(BATCH, 25.0),
                status=np.full(BATCH, 3, np.uint32), seq=np.arange(BATCH, dtype=np.uint64) + t * BATCH,
            )  # fmt: skip
            row.append(b)
        if hasattr(codec, "encode_imu_bundle"):
            out.append([_message(keys.imu_raw_bundle("bench/s01"), codec.encode_imu_bundle("bench/s01", row))])
        else:
            out.append([_message(keys.imu_raw("bench/s01", b.sensor), codec.encode_imu(b)) for b in row])
    return out


def fusion_cost(ticks: int) -> float:
    """µs of CPU per sensor-sample of the receive callback and the tick, without the bus."""
    import services.fusion.service as fusion_service
    from services.fusion.bank import warm_up
    from services.fusion.config import load_fusion_config
    from services.fusion.resume import Resume

    cfg = load_fusion_config()
    f = fusion_service.Fusion(cfg, None)
    warm_up(cfg.params)
    f.svc = _Service()
    if not hasattr(Resume, "for_config"):
        raise SystemExit("this tree predates Resume.for_config: run its own bench/live_path_python.py instead")
    f.resume = Resume.for_config(cfg, f.svc.counters, f.svc.error, checkpoints=False)
    fusion_service.declare_lossless_publisher = lambda *a, **k: _DropPublisher()
    msgs = _raw_samples(ticks + 50)

    def run(rows):
        for row in rows:
            for m in row:
                f._on_raw(m)
            f._process(f._take_pending())

    run(msgs[:50])  # every sensor started
    c0 = time.process_time()
    run(msgs[50:])
    return (time.process_time() - c0) / (ticks * NODES * BATCH) * 1e6


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=20_000, help="hub frames for ingest (default 20000)")
    ap.add_argument("--ticks", type=int, default=1000, help="fusion ticks of 12 sensors x 10 samples (default 1000)")
    ap.add_argument("--tree", type=Path, default=ROOT, help="checkout whose code runs (default this)")
    ap.add_argument("--only", choices=("ingest", "fusion"), default=None, help="measure one service (default both)")
    ap.add_argument("--pause-ms", type=float, default=0.0, help="ingest: sleep before each tick, untimed (default 0)")
    a = ap.parse_args(argv)
    if a.only != "fusion":
        ing = ingest_cost(a.frames, a.pause_ms / 1000)
        print(
            f"ingest: decode {ing['decode']:.2f} + pipeline {ing['pipeline']:.2f} + encode {ing['encode']:.2f} "
            f"= {sum(ing.values()):.2f} us CPU per sensor-sample"
        )
    if a.only != "ingest":
        print(f"fusion: callback + tick {fusion_cost(a.ticks):.2f} us CPU per sensor-sample (no bus, no checkpoints)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
