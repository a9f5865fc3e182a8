"""Training windows from the dataset builder's output (``imocap data build --out DIR``).

A split file ``DIR/<split>.npz`` holds concatenated sequences (``seq_start``/``seq_len``). Inputs are
computed once per sequence with :func:`imocap.core.pose.features.model_inputs` (per sequence, so that
the 3-parameter+rate input's rates never straddle two sequences) from the clean
(``q_world_from_sensor``, pre-training) or augmented (``q_world_from_sensor_aug``, fine-tuning,
thesis §7.4.1) orientations; targets with :func:`features.targets`. The builder's sensors are mounted
with identity rotation (``DEFAULT_SITES``), so sensor orientations are segment orientations.

Kind ``dip`` (the DIP-style baseline) also needs sensor accelerations, which the builder does not
store: they are synthesised from ``joint_rotvec`` (:mod:`imocap.core.dataset.accelerations`), and for
the augmented inputs seen through the augmented orientations plus noise, seeded by the sequence.

Windows are random subsequences of ``window`` frames; a sequence shorter than that (HDM05's cut clips
are ~2 s) is zero-padded at the end and its padding carries weight 0 in the loss; sequences shorter
than ``min_len`` are skipped. Sampling is proportional to a sequence's usable length, and every batch
is a pure function of (seed, phase, step), so a resumed run sees the same batches.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from imocap.core.body.skeleton import rest_offsets
from imocap.core.dataset import accelerations
from imocap.core.pose import features

INPUT_KEYS = {"clean": "q_world_from_sensor", "aug": "q_world_from_sensor_aug"}


@dataclass
class SplitData:
    """One split's sequences as model inputs and targets."""

    x: list[np.ndarray]  # per sequence float32 [T, n_inputs] (30; 60 for kind 'dip')
    y: list[np.ndarray]  # per sequence float32 [T, 45]
    names: list[str]
    sources: list[str]
    rate_hz: float

    @property
    def frames(self) -> int:
        return int(sum(len(a) for a in self.x))

    def summary(self) -> dict:
        by_src: dict[str, float] = {}
        for s, a in zip(self.sources, self.x, strict=True):
            by_src[s] = by_src.get(s, 0.0) + len(a) / self.rate_hz / 60.0
        return {
            "sequences": len(self.x),
            "frames": self.frames,
            "minutes": round(self.frames / self.rate_hz / 60.0, 2),
            "minutes_by_source": {k: round(v, 2) for k, v in sorted(by_src.items())},
        }


def load_split(
    path: str | Path, kind: str = "6param", inputs: str = "clean", rate_hz: float = 60.0, acc_height_m=None
) -> SplitData:
    """Read ``path`` (a builder ``<split>.npz``) and compute inputs of ``kind`` from ``inputs`` ('clean'|'aug').

    acc_height_m: kind ``dip`` only, the stature (m) of the body whose sensor sites give the
    accelerations (None: the default body; other values probe the baseline's sensitivity to it)."""
    if inputs not in INPUT_KEYS:
        raise ValueError(f"inputs must be one of {', '.join(INPUT_KEYS)}, got '{inputs}'")
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path} not found: build it with 'imocap data build --out {path.parent}'")
    with np.load(path) as z:
        q = z[INPUT_KEYS[inputs]]
        q_true = z[INPUT_KEYS["clean"]] if kind == "dip" else None
        jr = z["joint_rotvec"]
        starts, lens = z["seq_start"], z["seq_len"]
        names = [str(s) for s in z["seq_name"]]
        sources = [str(s) for s in z["seq_source"]]
        sensors = [str(s) for s in z["sensors"]]
    offsets = None if acc_height_m is None else rest_offsets(acc_height_m)
    xs, ys = [], []
    for s, n, name in zip(starts, lens, names, strict=True):
        acc = None
        if kind == "dip":
            acc = accelerations.sensor_accelerations(jr[s : s + n], rate_hz, sensors, offsets)
            if inputs == "aug":
                rng = np.random.default_rng([zlib.crc32(name.encode()), int(s)])
                acc = accelerations.augment_accelerations(acc, q_true[s : s + n], q[s : s + n], rng)
        xs.append(features.model_inputs(q[s : s + n], kind, sensors, rate_hz, acc_world=acc))
        ys.append(features.targets(jr[s : s + n]))
    return SplitData(xs, ys, names, sources, rate_hz)


class WindowSampler:
    """Random [B, window] batches (x, y, weight) from a SplitData, a pure function of the key."""

    def __init__(self, data: SplitData, window: int = 300, min_len: int = 60):
        self.data, self.window = data, window
        self.index = [i for i, a in enumerate(data.x) if len(a) >= min_len]
        if not self.index:
            raise ValueError(f"no sequence has at least {min_len} frames")
        lens = np.array([len(data.x[i]) for i in self.index], dtype=float)
        self.p = lens / lens.sum()  # every frame about equally likely

    def batch(self, batch: int, key: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        rng = np.random.default_rng(list(key))
        seqs = rng.choice(len(self.index), size=batch, p=self.p)
        n_in, n_out = self.data.x[0].shape[-1], self.data.y[0].shape[-1]
        x = np.zeros((batch, self.window, n_in), np.float32)
        y = np.zeros((batch, self.window, n_out), np.float32)
        w = np.zeros((batch, self.window), np.float32)
        for b, k in enumerate(seqs):
            i = self.index[k]
            n = len(self.data.x[i])
            s = int(rng.integers(0, n - self.window + 1)) if n > self.window else 0
            m = min(n, self.window)
            x[b, :m], y[b, :m], w[b, :m] = self.data.x[i][s : s + m], self.data.y[i][s : s + m], 1.0
        return x, y, w


def fixed_windows(data: SplitData, window: int = 300, min_len: int = 1):
    """Deterministic non-overlapping windows covering every sequence (validation): x, y, weight arrays."""
    xs, ys, ws = [], [], []
    for a, t in zip(data.x, data.y, strict=True):
        n = len(a)
        if n < min_len:
            continue
        for s in range(0, n, window):
            m = min(window, n - s)
            xw = np.zeros((window, a.shape[-1]), np.float32)
            yw = np.zeros((window, t.shape[-1]), np.float32)
            ww = np.zeros(window, np.float32)
            xw[:m], yw[:m], ww[:m] = a[s : s + m], t[s : s + m], 1.0
            xs.append(xw)
            ys.append(yw)
            ws.append(ww)
    return np.stack(xs), np.stack(ys), np.stack(ws)
