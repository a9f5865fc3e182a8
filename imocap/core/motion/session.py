"""Sessions: segments of procedural motion joined into one continuous motion.

Every generator starts and ends in the subject's neutral stance at rest (zero velocity), so joining
needs only to place each segment where the previous one ended: it is turned about the vertical to the
previous heading and moved to the previous pelvis position. A short blend (minimum-jerk slerp of
joint rotations, linear in root position) absorbs any residual difference, so joint angles and the
root are continuous with continuous velocity across boundaries (tested).
"""

from __future__ import annotations

import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.motion import Motion
from imocap.core.motion.profiles import min_jerk

#: Blend length (s) at each boundary.
BLEND_S = 0.3


def heading_of(motion: Motion, frame: int) -> float:
    """Heading (rad, about SMPL +y; 0 = facing +z) of the pelvis at ``frame``."""
    q = rot.from_rotvec(motion.joint_rotvec[frame, 0])
    f = rot.rotate(q, [0.0, 0.0, 1.0])
    return float(np.arctan2(f[0], f[2]))


def place(motion: Motion, heading: float, start_xz: tuple[float, float]) -> Motion:
    """A copy of ``motion`` turned about vertical so frame 0 faces ``heading`` (rad) and moved so its
    frame-0 root (x, z) is ``start_xz`` (m); height is kept."""
    dpsi = heading - heading_of(motion, 0)
    q_turn = rot.from_rotvec([0.0, dpsi, 0.0])
    rv = motion.joint_rotvec.copy()
    rv[:, 0] = rot.as_rotvec(rot.mul(q_turn, rot.from_rotvec(rv[:, 0])))
    root = motion.root_pos.copy()
    rel = root - root[0] * np.array([1.0, 0.0, 1.0])
    root = rot.rotate(q_turn, rel) + np.array([start_xz[0], 0.0, start_xz[1]])
    return Motion(
        motion.name, motion.rate_hz, rv, root, motion.offsets, motion.source, motion.licence, dict(motion.meta)
    )


def concatenate(motions: list[Motion], name: str = "session", blend_s: float = BLEND_S) -> Motion:
    """Join motions (same rate and body) end to start; meta['segments'] lists each part's name, frames
    [start, stop) and its own meta."""
    if not motions:
        raise ValueError("concatenate: no motions to join")
    rate = motions[0].rate_hz
    for m in motions:
        if m.rate_hz != rate:
            raise ValueError(f"concatenate: '{m.name}' is at {m.rate_hz} Hz, the first segment at {rate} Hz")
        if not np.allclose(m.offsets, motions[0].offsets):
            raise ValueError(f"concatenate: '{m.name}' has a different body (offsets); generate all with one subject")
    parts_rv, parts_root, segments = [], [], []
    start = 0
    prev = None
    for m in motions:
        if prev is not None:
            m = place(m, heading_of(prev, prev.n_frames - 1), (prev.root_pos[-1, 0], prev.root_pos[-1, 2]))
            nb = min(int(round(blend_s * rate)), m.n_frames)
            if nb > 0:
                w = min_jerk((np.arange(nb) + 1) / nb)
                q_last = rot.from_rotvec(prev.joint_rotvec[-1])
                q_new = rot.from_rotvec(m.joint_rotvec[:nb])
                q_b = rot.slerp(
                    np.broadcast_to(q_last, q_new.shape), q_new, np.broadcast_to(w[:, None], q_new.shape[:-1])
                )
                rv = m.joint_rotvec.copy()
                rv[:nb] = rot.as_rotvec(q_b)
                root = m.root_pos.copy()
                root[:nb] += (1.0 - w)[:, None] * (prev.root_pos[-1] - m.root_pos[0])
                m = Motion(m.name, rate, rv, root, m.offsets, m.source, m.licence, m.meta)
        parts_rv.append(m.joint_rotvec)
        parts_root.append(m.root_pos)
        segments.append({"name": m.name, "start": start, "stop": start + m.n_frames, "meta": _jsonable(m.meta)})
        start += m.n_frames
        prev = m
    return Motion(
        name,
        rate,
        np.concatenate(parts_rv),
        np.concatenate(parts_root),
        motions[0].offsets,
        meta={"segments": segments, "height_m": motions[0].meta.get("height_m")},
    )


def _jsonable(meta: dict) -> dict:
    """meta without per-frame arrays (kept small: sessions list their segments' parameters)."""
    return {k: v for k, v in meta.items() if not isinstance(v, np.ndarray)}
