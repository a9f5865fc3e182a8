"""CPU of one fusion checkpoint save, per sensor: the state taken from the bank and the file written.

    .venv/bin/python bench/fusion_checkpoint_cost.py      # ~5 s

A replica saves every sensor whose state moved once a second (services/fusion/resume.py, Resume.save_all): it
takes the state from the packed bank on the main thread, and writes the file on a writer thread. Both ways of
taking it are timed: ``packed`` (the bank's row as it is, what the service does) and ``unpacked`` (an
Ekf2State of ~90 fields first, what it did before); the files are the same bytes.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from imocap.core.fusion.state import Ekf2State
from services.fusion import checkpoint as ckpt
from services.fusion.bank import SensorBank

KEY = ("bench/s01", "pelvis")


def _cpu_us(fn, n: int = 300) -> float:
    fn()
    t0 = time.process_time()
    for _ in range(n):
        fn()
    return (time.process_time() - t0) / n * 1e6


def main() -> int:
    bank = SensorBank()
    bank.add(KEY, Ekf2State.initial(1, 1000.0))
    folder = Path(tempfile.mkdtemp(prefix="ckpt-bench-"))
    for name, take in (("packed", bank.packed), ("unpacked", bank.state)):
        state = _cpu_us(lambda take=take: take(KEY))
        ck = ckpt.Checkpoint(*KEY, take(KEY), t_last_ns=1, rx_last_ns=1, wall_ns=1, filter="ekf2", params_json="{}")
        write = _cpu_us(lambda ck=ck: ckpt.save(folder, ck))
        print(f"{name}: take the state {state:.0f} us + write the file {write:.0f} us CPU a sensor")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
