"""Recorded sessions for the page, from the store's history queryable (never from its files: the store may be
on another machine): the list of a subject's sessions, one session's poses for scrubbing, and its exports.

A session's poses are read with ``keys=<subject>/pose`` page by page (``.../history/more``), at most
``MAX_FRAMES_READ``; the page gets at most ``max_frames`` of them, evenly spaced, and the exports get them all.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from imocap.bus import keys
from imocap.bus.codec import CodecError, decode_pose
from imocap.core.store.export import ExportError, pose_motion, write_pose_bvh, write_pose_csv
from services.dashboard.state import total_sigma
from services.store.history import query_history

MAX_FRAMES_READ = 60 * 60 * 20  # 20 minutes at 60 Hz
TIMEOUT_S = 60.0  # the store reads its files to answer: a long recording under load takes tens of seconds
EXPORT_FORMATS = ("csv", "bvh")


class HistoryUnavailable(RuntimeError):
    """The store did not answer or refused; the message says which (shown on the page)."""


def sessions(session, subject: str) -> list[dict]:
    """The subject's recorded files as the store lists them (newest last)."""
    keys.validate_subject(subject)
    r = query_history(session, subject, list_sessions=True, timeout=TIMEOUT_S)
    if r.sessions is None:
        raise HistoryUnavailable("; ".join(r.errors) or f"history of {subject}: the store sent no listing")
    return r.sessions


def read_poses(session, subject: str, from_ns: int | None, to_ns: int | None) -> list:
    """Decoded PoseFrames of ``subject`` with hub time in [from_ns, to_ns), in time order."""
    keys.validate_subject(subject)
    out, skip, start = [], 0, from_ns
    while len(out) < MAX_FRAMES_READ:
        r = query_history(
            session, subject, from_ns=start, to_ns=to_ns, keyexpr=keys.pose(subject), skip=skip, timeout=TIMEOUT_S
        )
        if r.errors:  # no answer, a refusal, or an answer cut by the timeout (never shown as the whole session)
            raise HistoryUnavailable("; ".join(r.errors))
        for it in r.items:
            try:
                out.append(decode_pose(it.data))
            except CodecError:
                continue
        if not r.more:
            break
        start, skip = int(r.more["next_from"]), int(r.more["skip"])
    return out


def session_frames(poses: list, max_frames: int) -> dict:
    """At most ``max_frames`` evenly spaced poses for scrubbing: t_s [T], rv [T][72], sigma_deg [T][24]."""
    if not poses:
        return {"frames": 0, "t_s": [], "rv": [], "sigma_deg": [], "implausible": [], "mode": []}
    pick = np.unique(np.linspace(0, len(poses) - 1, min(max_frames, len(poses))).round().astype(int))
    chosen = [poses[i] for i in pick]
    sig = np.degrees(np.stack([np.nanmax(total_sigma(p), axis=1) for p in chosen]))
    return {
        "frames": len(poses),
        "t_s": [round(p.t_ns / 1e9, 4) for p in chosen],
        "rv": np.round(np.stack([p.joint_rotvec.ravel() for p in chosen]), 4).tolist(),
        "sigma_deg": np.round(np.nan_to_num(sig, nan=-1.0), 1).tolist(),
        "implausible": [int(p.implausible_joints) for p in chosen],
        "mode": [p.mode for p in chosen],
    }


def export(poses: list, subject: str, fmt: str) -> Path:
    """Write the poses as CSV (with σ) or BVH into a temporary file; its path (the caller deletes it)."""
    if fmt not in EXPORT_FORMATS:
        raise ExportError(f"export format {fmt!r}: choose one of {', '.join(EXPORT_FORMATS)}")
    if not poses:
        raise ExportError(f"{subject}: no pose frames in this session to export")
    t = np.array([p.t_ns for p in poses], np.int64)
    rv = np.stack([p.joint_rotvec for p in poses])
    fd, name = tempfile.mkstemp(prefix="imocap-dashboard-", suffix=f".{fmt}")
    os.close(fd)
    path = Path(name)
    if fmt == "csv":
        nan = np.full((24, 3), np.nan)
        sa = np.stack([nan if p.sigma_aleatoric is None else p.sigma_aleatoric for p in poses])
        se = np.stack([nan if p.sigma_epistemic is None else p.sigma_epistemic for p in poses])
        write_pose_csv(path, t, rv, sa, se, flags=np.array([p.flags for p in poses]), modes=[p.mode for p in poses])
    else:
        write_pose_bvh(path, pose_motion(subject.replace("/", "_"), t, rv))
    return path
