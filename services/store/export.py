"""Decode a recording's poses and joint angles and hand them to the exports in imocap/core/store/export.py."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from imocap.bus import keys
from imocap.bus.codec import decode_joints, decode_pose
from imocap.core.store.export import (
    ExportError,
    pose_motion,
    write_joints_csv,
    write_mot,
    write_pose_bvh,
    write_pose_csv,
)
from imocap.core.store.mcap_file import is_complete, read_messages, scan


def recorded(path: Path, kinds: tuple[str, ...]):
    """(topic, log_time, data) of the messages of ``kinds`` (key kinds) in a recording, in log-time order."""
    out = []
    if is_complete(path):
        for topic, m, _ in read_messages(path):
            p = keys.parse(topic)
            if p is not None and p.kind in kinds:
                out.append((topic, m.log_time, m.data))
    else:

        def on(ch, m):
            p = keys.parse(ch.topic)
            if p is not None and p.kind in kinds:
                out.append((ch.topic, m.log_time, m.data))

        res = scan(path, on)
        if res.message_count == 0 and res.error:
            raise ExportError(f"{path}: not a readable MCAP recording ({res.error})")
        out.sort(key=lambda x: x[1])
    return out


def export_file(path: Path, fmt: str, out_dir: Path, *, subject: str | None = None) -> list[tuple[Path, int]]:
    """Write the exports of every subject (or ``subject``) in ``path`` into ``out_dir``; [(file, rows)]."""
    poses: dict[str, list] = defaultdict(list)
    joints: dict[str, list] = defaultdict(list)
    for topic, _, data in recorded(path, ("pose", "joints")):
        p = keys.parse(topic)
        if subject and p.subject != subject:
            continue
        (poses if p.kind == "pose" else joints)[p.subject].append(data)
    if not poses and not joints:
        what = f" of {subject}" if subject else ""
        raise ExportError(
            f"{path}: no pose frames or joint angles{what} in this recording (only raw and orientation? replay it "
            "through fusion, anatomy and pose with 'imocap replay' while 'imocap store serve' records)"
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[tuple[Path, int]] = []
    stem = path.stem
    for subj in sorted(set(poses) | set(joints)):
        base = f"{stem}_{subj.replace('/', '_')}"
        frames = [decode_pose(d) for d in poses.get(subj, [])]
        if frames:
            t = np.array([f.t_ns for f in frames], np.int64)
            rv = np.stack([f.joint_rotvec for f in frames])
            if fmt == "csv":
                sa = np.stack([_or_nan(f.sigma_aleatoric) for f in frames])
                se = np.stack([_or_nan(f.sigma_epistemic) for f in frames])
                fl = np.array([f.flags for f in frames])
                p = out_dir / f"{base}_pose.csv"
                written.append((p, write_pose_csv(p, t, rv, sa, se, flags=fl, modes=[f.mode for f in frames])))
            elif fmt == "bvh":
                root = None
                if all(f.root_position is not None for f in frames):
                    root = np.stack([f.root_position for f in frames])
                p = out_dir / f"{base}.bvh"
                written.append((p, write_pose_bvh(p, pose_motion(base, t, rv, root))))
            else:
                p = out_dir / f"{base}.mot"
                written.append((p, write_mot(p, t, rv, name=base)))
        if fmt == "csv" and joints.get(subj):
            blocks = [decode_joints(d) for d in joints[subj]]
            names, seqs = blocks[0].joints, blocks[0].sequences
            same = [b for b in blocks if b.joints == names]
            t = np.concatenate([b.t_ns for b in same])
            a = np.concatenate([b.angles for b in same])
            s = np.concatenate([b.sigma if b.sigma is not None else np.full_like(b.angles, np.nan) for b in same])
            p = out_dir / f"{base}_joints.csv"
            written.append((p, write_joints_csv(p, t, names, seqs, a, s, blocks[0].convention)))
    if not written:
        raise ExportError(f"{path}: no pose frames to export as {fmt} (joint angles export as csv only)")
    return written


def _or_nan(a):
    return np.full((24, 3), np.nan) if a is None else a
