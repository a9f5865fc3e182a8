"""Rehearsal for fine-tuning: whole sequences of the base model's own training data mixed into the
fine-tuning split, so that the tuned model forgets less of the motion it was trained on.

A model fine-tuned on a few exercises alone loses accuracy and σ calibration on other motion
(docs/benchmarks.md, Pose fine-tuning). :func:`append_replay` appends sequences of a built split (the
dataset builder's ``train.npz``, ``imocap data build``) to a fine-tuning ``train.npz``: drawn without
replacement in an order fixed by ``seed`` until ``minutes`` of motion, skipping any sequence whose name
contains a held-out clip's name (so a held-out clip can never come back through the replay data).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: per-frame arrays of a builder split, concatenated over sequences.
FRAME_KEYS = ("joint_rotvec", "q_world_from_sensor", "q_world_from_sensor_aug", "yaw_error")
RATE_HZ = 60.0


def pick_sequences(lens: np.ndarray, names: list[str], minutes: float, seed: int, exclude: list[str]) -> list[int]:
    """Indices of sequences (lens [K] frames) drawn in a seeded order until ``minutes`` at 60 Hz."""
    order = np.random.default_rng([seed, 0x5E9]).permutation(len(lens))
    want, got, out = minutes * 60.0 * RATE_HZ, 0, []
    for i in order:
        if got >= want:
            break
        if any(e in names[i] for e in exclude):
            continue
        out.append(int(i))
        got += int(lens[i])
    return sorted(out)


def append_replay(train_npz: Path, replay_npz: Path, minutes: float, seed: int, exclude: list[str]) -> dict:
    """Rewrite ``train_npz`` with ``minutes`` of ``replay_npz``'s sequences appended; returns what was added.

    exclude: name fragments (held-out clip names) of sequences never to add."""
    replay_npz = Path(replay_npz)
    if not replay_npz.is_file():
        raise FileNotFoundError(f"--replay {replay_npz} not found: build it with 'imocap data build --out DIR'")
    with np.load(train_npz) as a, np.load(replay_npz) as b:
        if list(a["sensors"]) != list(b["sensors"]):
            raise ValueError(f"--replay {replay_npz}: sensors {list(b['sensors'])} differ from {list(a['sensors'])}")
        names_b = [str(s) for s in b["seq_name"]]
        picked = pick_sequences(b["seq_len"], names_b, minutes, seed, exclude)
        spans = [(int(b["seq_start"][i]), int(b["seq_len"][i])) for i in picked]
        out = {}
        for k in FRAME_KEYS:
            arr = b[k]  # an NpzFile decompresses the whole array at every access: once per key
            out[k] = np.concatenate([a[k], *(arr[s : s + n] for s, n in spans)])
        lens = np.concatenate([a["seq_len"], [n for _, n in spans]]).astype(np.int64)
        out["seq_name"] = np.concatenate([a["seq_name"], [names_b[i] for i in picked]])
        sources = [str(b["seq_source"][i]) for i in picked]
        out["seq_source"] = np.concatenate([a["seq_source"], sources])
        out["sensors"] = a["sensors"]
    out["seq_len"] = lens
    out["seq_start"] = np.concatenate([[0], np.cumsum(lens)[:-1]]).astype(np.int64)
    np.savez_compressed(train_npz, **out)
    by_src: dict[str, float] = {}
    for src, (_, n) in zip(sources, spans, strict=True):
        by_src[src] = by_src.get(src, 0.0) + n / RATE_HZ / 60.0
    return {
        "file": str(replay_npz),
        "sequences": len(picked),
        "minutes": sum(n for _, n in spans) / RATE_HZ / 60.0,
        "minutes_by_source": {k: round(v, 2) for k, v in sorted(by_src.items())},
    }
