"""Does the streaming engine's carried state hold up over a long stream? Streaming vs window engine, per minute.

A built split (``imocap data build``: ``DIR/val.npz`` by default, 144 sequences, 9 min) is played as ONE subject's
stream: its sequences back to back, so the stream has the jumps of a person who changes movement (and of a new
person) every few seconds. Both engines of :class:`imocap.core.pose.online.OnlineScheduler` (130/30, hop 5,
deterministic M = 1 by default) predict every frame from the augmented inputs; the table gives the mean MPJAE of
the 15 predicted joints per stretch of the stream for each and their ratio, and the CPU time of each engine. A
forward state that drifted away from what the model was trained on would show as a ratio growing along the stream.

    imocap bench pose-stream [--data data_build/full/val.npz] [--samples 1] [--parts 9]
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from imocap.core.pose.features import MAJOR_JOINTS
from imocap.core.pose.metrics import joint_angle_error_deg
from imocap.core.pose.online import OnlineScheduler, PoseFrames, WindowParams
from imocap.runtime.pose_model import DEFAULT_MODEL_DIR, PoseModel, engine

DEFAULT_DATA = Path("data_build/full/val.npz")


def one_stream(model: PoseModel, kind: str, q: np.ndarray, sensors: list[str], samples: int) -> np.ndarray:
    """[T, 24, 3] rad: the online estimate of the whole stream q [T, 6, 4] with engine ``kind``."""
    sched = OnlineScheduler(engine(model, samples, kind), WindowParams(hop=5, samples=samples))
    sched.push("bench/long", np.arange(len(q)), q, sensors)
    parts = [p for p in (sched.step().get("bench/long"), sched.flush("bench/long")) if p is not None]
    return PoseFrames.concat(parts).joint_rotvec()


def frame_error_deg(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """[T] mean angle (deg) between predicted and true rotations of the 15 predicted joints."""
    return joint_angle_error_deg(pred, truth)[:, list(MAJOR_JOINTS)].mean(axis=1)


def main(data: Path = DEFAULT_DATA, model_dir: Path | None = None, samples: int = 1, parts: int = 9) -> dict:
    """Print the per-stretch table; returns {stream, window: [parts] deg, cpu_s: {...}}."""
    if not Path(data).is_file():
        raise FileNotFoundError(f"{data} not found: build the splits first (imocap data build --out data_build/full)")
    d = np.load(data)
    q, y, sensors = d["q_world_from_sensor_aug"].astype(float), d["joint_rotvec"].astype(float), list(d["sensors"])
    model = PoseModel.load(model_dir or DEFAULT_MODEL_DIR)
    err, cpu = {}, {}
    for kind in ("stream", "window"):
        c0 = time.process_time()
        err[kind] = frame_error_deg(one_stream(model, kind, q, sensors, samples), y)
        cpu[kind] = time.process_time() - c0
    T = len(q)
    print(f"{data}: {T} frames ({T / 3600:.1f} min at 60 Hz) as one stream, model {model.model_id}, M={samples}")
    print(f"CPU: stream {cpu['stream']:.1f} s, window {cpu['window']:.1f} s ({cpu['window'] / cpu['stream']:.1f}×)\n")
    print("| stretch | frames | stream MPJAE (deg) | window MPJAE (deg) | stream / window |\n|---|---|---|---|---|")
    out = {"stream": [], "window": [], "cpu_s": cpu, "frames": T}
    for i, idx in enumerate(np.array_split(np.arange(T), parts)):
        s, w = float(err["stream"][idx].mean()), float(err["window"][idx].mean())
        out["stream"].append(s)
        out["window"].append(w)
        print(f"| {i + 1} of {parts} | {idx[0]}–{idx[-1]} | {s:.2f} | {w:.2f} | {s / w:.3f} |")
    s, w = float(err["stream"].mean()), float(err["window"].mean())
    print(f"| all | {T} | {s:.2f} | {w:.2f} | {s / w:.3f} |")
    return out
