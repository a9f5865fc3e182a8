"""What ``imocap data build --prune-invalid`` would cut from a built train split, per source.

    python bench/limits_prune_stats.py [data_build/full/train.npz]

Judges every frame with the shipped joint-limit nets (imocap.core.dataset.prune.nets_judge) and counts
the invalid frames and the dropped ones (invalid, or in valid runs shorter than 1 s), per source.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from imocap.core.dataset.prune import nets_judge, valid_runs


def main(path: str = "data_build/full/train.npz") -> None:
    with np.load(path) as z:
        rotvec, starts, lens, sources = (z[k] for k in ("joint_rotvec", "seq_start", "seq_len", "seq_source"))
    judge = nets_judge()
    t, c = time.time(), time.process_time()
    for src in sorted(set(sources)):
        n = bad = dropped = 0
        for a, length, s in zip(starts, lens, sources, strict=True):
            if s != src:
                continue
            v = judge(rotvec[a : a + length])
            n += length
            bad += int((~v).sum())
            dropped += length - sum(b - a for a, b in valid_runs(v))
        print(f"{src}: {bad} invalid, {dropped} dropped of {n} frames ({100 * dropped / n:.2f} %)")
    print(f"{time.time() - t:.0f} s wall, {time.process_time() - c:.0f} CPU-s")


if __name__ == "__main__":
    main(*sys.argv[1:])
