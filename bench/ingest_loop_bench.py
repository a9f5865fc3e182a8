"""The ingest service's own loop, live, in this process: CPU of its thread per sensor-sample.

    .venv/bin/python bench/ingest_loop_bench.py                   # ~20 s: 12 nodes at 1 kHz, 10-s run
    .venv/bin/python bench/ingest_loop_bench.py --tree /tmp/old   # the same on another checkout (A/B)
    .venv/bin/python bench/ingest_loop_bench.py --split           # also the thread's CPU per step of the loop
    .venv/bin/python bench/ingest_loop_bench.py --read-pause 10 8192  # the loop's read pause caps: ms, bytes

Between bench/live_path_python.py (the tick's code in a tight loop, no bus, no waiting) and
bench/live_path_bench.py (every service a process, ~90 s and both cores): a real router and ``imocap hub-sim
--pty`` (12 nodes at 1 kHz, field at 500 Hz) as processes, and ``services.ingest.service.Ingest`` run here on
that pty, so its loop reads, sleeps, decodes, batches and puts as in ``imocap ingest``. The thread time of that
loop, from ``--skip`` seconds after its start (start-up left out) to its end, is divided by the sensor-samples
it decoded meanwhile. Only ingest's main thread is counted (zenoh's own threads are not).
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from procs import free_port, start, tree_from_argv  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TREE = tree_from_argv(sys.argv, ROOT)
sys.path.insert(0, str(TREE))

import argparse  # noqa: E402
import os  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

NODES = 12


#: With --split: the loop's steps, each timed (thread CPU, all calls after the start-up) where the tree has it.
STEPS = ("port.read", "_decode_due", "_pause_for_batch", "decoder.feed_reads", "pipeline.batches",
         "pipeline.process", "pipeline.due_batches", "pipeline.flush_due", "_publish", "_check_nodes")  # fmt: skip


def _time_steps(ingest, spent: dict[str, int], counting) -> None:
    """Wrap each of STEPS that ``ingest`` has so that its thread CPU (ns) adds up in ``spent`` once ``counting()``."""
    for step in STEPS:
        owner_name, _, name = step.rpartition(".")
        owner = getattr(ingest, owner_name) if owner_name else ingest
        f = getattr(owner, name, None)
        if f is None:
            continue

        def timed(*a, _f=f, _step=step, **k):
            t0 = time.thread_time_ns()
            try:
                return _f(*a, **k)
            finally:
                if counting():
                    spent[_step] = spent.get(_step, 0) + time.thread_time_ns() - t0

        setattr(owner, name, timed)


def loop_cost(seconds: float, skip: float, split: bool = False, read_pause=None) -> tuple[float, int, dict]:
    """(µs of the loop thread's CPU per sensor-sample, sensor-samples counted, {step: µs per sensor-sample})."""
    from imocap.bus.config import BusConfig, read_file
    from imocap.cli._proc import command_argv, stop_process
    from services.ingest import service
    from services.ingest.config import load_ingest_config

    tmp = Path(tempfile.mkdtemp(prefix="ingest-loop-"))
    env = {"PYTHONPATH": str(TREE)}
    ep = f"tcp/127.0.0.1:{free_port()}"
    logs: dict[str, list[str]] = {"router": [], "hub": []}
    router = start(command_argv("router", "--listen", ep), "(ready)", logs["router"], env=env, cwd=TREE)
    hub_args = ["hub-sim", "--pty", str(tmp / "hub"), "--nodes", str(NODES), "--rate", "1000", "--wait-start",
                "--seconds", f"{seconds + 4:g}", "--subject", "bench/s01",
                "--write-ingest-config", str(tmp / "i.json5")]  # fmt: skip
    hub = start(command_argv(*hub_args), "waiting for START", logs["hub"], env=env, cwd=TREE)
    try:
        cfg = load_ingest_config(read_file(tmp / "i.json5"), {}, port=str(tmp / "hub"))
        if read_pause:
            service.READ_PAUSE_MAX_S, service.READ_PAUSE_MAX_BYTES = read_pause[0] / 1000, int(read_pause[1])
        ingest = service.Ingest(cfg, BusConfig(connect=(ep,)))
        mark: dict[str, float] = {}
        spent: dict[str, int] = {}
        if split:
            _time_steps(ingest, spent, lambda: "cpu" in mark and "cpu_end" not in mark)
        decode, loop, t_start = ingest._decode, ingest._loop, time.monotonic()

        def counted_decode() -> None:  # the first decode after ``skip`` starts the count
            if "cpu" not in mark and time.monotonic() - t_start >= skip:
                mark.update(cpu=time.thread_time(), frames=ingest.decoder.stats.frames)
            decode()

        def counted_loop(deadline) -> None:  # the count ends with the loop (not the flush and close after it)
            loop(deadline)
            mark.update(cpu_end=time.thread_time(), frames_end=ingest.decoder.stats.frames)

        ingest._decode, ingest._loop = counted_decode, counted_loop
        ingest.run(seconds=seconds)
        samples = max(int(mark["frames_end"] - mark["frames"]) * NODES, 1)
        steps = {k: v / 1e3 / samples for k, v in spent.items()}
        return (mark["cpu_end"] - mark["cpu"]) / samples * 1e6, samples, steps
    finally:
        stop_process(hub)
        stop_process(router)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="how long the loop runs (default 10)")
    ap.add_argument("--skip", type=float, default=2.0, help="seconds of the loop not counted (default 2)")
    ap.add_argument("--tree", type=Path, default=ROOT, help="checkout whose code runs (default this)")
    ap.add_argument("--split", action="store_true", help="also the CPU of each step of the loop (adds a little)")
    ap.add_argument("--read-pause", nargs=2, type=float, metavar=("MS", "BYTES"), default=None,
                    help="caps on the pause between reads (default the service's: 4 ms, 2048)")  # fmt: skip
    a = ap.parse_args(argv)
    if a.seconds <= a.skip:
        ap.error("--seconds must be longer than --skip")
    us, n, steps = loop_cost(a.seconds, a.skip, a.split, a.read_pause)
    print(f"ingest loop ({TREE}): {us:.2f} us CPU of its thread per sensor-sample ({n} samples), "
          f"load {os.getloadavg()[0]:.2f}")  # fmt: skip
    if steps:
        print("  of which " + ", ".join(f"{k} {v:.2f}" for k, v in steps.items()) + " (nested steps count in both)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
