"""Procedural motion: plausible, smooth, joint-limit-respecting movements of the SMPL-style body, no data needed.

Use the registry::

    from imocap.core.motion import generate, MOTIONS
    walk = generate("walk", seconds=20, rate_hz=60, seed=3, speed_m_s=1.2)

``generate(name, seconds, rate_hz=60, seed=0, height_m=None, **params)`` draws a subject (stature,
tempo, amplitude, relaxed posture) from ``seed`` — or uses ``height_m`` — and runs the generator; the
same arguments always give the same motion. ``MOTIONS`` maps each name to its generator and a one-line
description; ``describe(name)`` lists a generator's parameters. Every motion starts and ends in the
subject's neutral stance (arms by the sides), so :func:`session` can join any of them smoothly.

Modules: channels (clinical angles ↔ SMPL joints, ranges), profiles (smooth time curves), subject
(random bodies), standing (planted-feet engine, I-pose, rest), leg_ik, ground (floor contact), gait
(walk), upper_body (arms, head, trunk), lower_body (squat, sit-to-stand, lunge), functional (§5.5.1
calibration), session (joining).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from imocap.core.body.motion import Motion
from imocap.core.motion.functional import arm_swing, functional_calibration, leg_swing
from imocap.core.motion.gait import walk
from imocap.core.motion.lower_body import lunge, sit_to_stand, squat
from imocap.core.motion.session import concatenate
from imocap.core.motion.standing import i_pose, rest
from imocap.core.motion.subject import Subject, random_subject
from imocap.core.motion.upper_body import arm_abduction, arm_raise, head_turn, trunk_bend


@dataclass(frozen=True)
class MotionInfo:
    """A registered generator: ``func(subject, seconds, rate_hz, rng, **params) -> Motion`` and what it makes."""

    func: Callable[..., Motion]
    description: str


def _mixed(
    subject: Subject,
    seconds: float,
    rate_hz: float,
    rng: np.random.Generator,
    *,
    include: Sequence[str] | None = None,
    start_with_i_pose: bool = True,
) -> Motion:
    """A random session: (I-pose first,) then random segments of the other motions until ``seconds``."""
    pool = list(include) if include is not None else [n for n in MOTIONS if n not in ("mixed", "i_pose")]
    for n in pool:
        if n not in MOTIONS or n == "mixed":
            raise ValueError(
                f"mixed: cannot include {n!r}; choose from {', '.join(k for k in MOTIONS if k != 'mixed')}"
            )
    lengths = {"walk": (8.0, 20.0), "rest": (2.0, 5.0), "functional_calibration": (20.0, 30.0), "i_pose": (2.0, 3.0)}
    plan: list[tuple[str, float]] = []
    left = float(seconds)
    if start_with_i_pose and left >= 4.0:
        d = min(2.0 + rng.uniform(0.0, 1.0), left)
        plan.append(("i_pose", d))
        left -= d
    while left > 1e-6:
        name = str(rng.choice(pool))
        lo, hi = lengths.get(name, (6.0, 14.0))
        d = float(rng.uniform(lo, hi))
        if left - d < 3.0:  # the last segment takes what is left (rest if that is short)
            d = left
            if d < lo:
                name = "rest" if d >= 0.5 else (plan[-1][0] if plan else "rest")
        plan.append((name, d))
        left -= d
    if plan and plan[-1][1] < 0.5 and len(plan) > 1:  # fold a sliver into the previous segment
        name, d = plan.pop()
        plan[-1] = (plan[-1][0], plan[-1][1] + d)
    # Whole frames per segment, the last taking the remainder, so the session has round(seconds·rate) frames.
    total = max(2, int(round(seconds * rate_hz)))
    frames = [max(2, int(round(d * rate_hz))) for _, d in plan]
    frames[-1] = max(2, total - sum(frames[:-1]))
    parts = [
        MOTIONS[name].func(subject, f / rate_hz, rate_hz, np.random.default_rng(rng.integers(2**63)))
        for (name, _), f in zip(plan, frames, strict=True)
    ]
    m = concatenate(parts, name="mixed")
    m.meta["height_m"] = subject.height_m
    return m


#: The demo subject's session plan: (motion, share of the time after the I-pose).
_CLINIC_PLAN: tuple[tuple[str, float], ...] = (("walk", 0.4), ("arm_raise", 0.2), ("squat", 0.2), ("rest", 0.2))


def _clinic_session(
    subject: Subject, seconds: float, rate_hz: float, rng: np.random.Generator, *, i_pose_s: float = 5.0
) -> Motion:
    """A rehabilitation session: a still I-pose of ``i_pose_s`` s (long enough for the orientation filters to
    converge and the anatomical calibration to capture it), then walking, arm raises, squats and rest. A session
    shorter than ``i_pose_s`` + 8 s shares its time out in the same proportions."""
    i_pose_s = min(i_pose_s, float(seconds) * i_pose_s / (i_pose_s + 8.0)) if seconds < i_pose_s + 8.0 else i_pose_s
    moving = float(seconds) - i_pose_s
    total = max(2, int(round(seconds * rate_hz)))
    frames = [int(round(i_pose_s * rate_hz))] + [int(round(share * moving * rate_hz)) for _, share in _CLINIC_PLAN]
    frames = [max(2, f) for f in frames]
    frames[-1] = max(2, total - sum(frames[:-1]))
    while sum(frames) > total:  # a clip of a few frames: take the excess from the longest part
        frames[int(np.argmax(frames))] -= 1
    names = ["i_pose"] + [n for n, _ in _CLINIC_PLAN]
    parts = [
        MOTIONS[n].func(subject, f / rate_hz, rate_hz, np.random.default_rng(rng.integers(2**63)))
        for n, f in zip(names, frames, strict=True)
    ]
    m = concatenate(parts, name="clinic_session")
    m.meta["height_m"] = subject.height_m
    return m


MOTIONS: dict[str, MotionInfo] = {
    "walk": MotionInfo(walk, "level walking from standing to standing at a chosen speed and cadence, optional turning"),
    "arm_raise": MotionInfo(arm_raise, "forward arm raises (shoulder flexion) to ~150°, one arm, both or alternating"),
    "arm_abduction": MotionInfo(arm_abduction, "sideways arm raises (shoulder abduction) to ~150°"),
    "squat": MotionInfo(squat, "body-weight squats with the feet flat and arms forward"),
    "sit_to_stand": MotionInfo(sit_to_stand, "repeated sitting down on and standing up from a chair"),
    "lunge": MotionInfo(lunge, "forward lunges, alternating legs, back heel rising"),
    "trunk_bend": MotionInfo(trunk_bend, "trunk bends: forward (hips and spine), sideways or twisting"),
    "head_turn": MotionInfo(head_turn, "head turns left/right (or nods, or tilts)"),
    "rest": MotionInfo(rest, "relaxed standing with postural sway"),
    "i_pose": MotionInfo(i_pose, "static I-pose: upright, arms by the sides (thesis §5.5 calibration pose)"),
    "leg_swing": MotionInfo(leg_swing, "straight-leg hip swings standing on the other leg (§5.5.1)"),
    "arm_swing": MotionInfo(arm_swing, "straight-arm shoulder swings back to front (§5.5.1)"),
    "functional_calibration": MotionInfo(
        functional_calibration, "I-pose, leg swings, arm swings, trunk bends, I-pose (thesis §5.5.1)"
    ),
    "clinic_session": MotionInfo(
        _clinic_session, "I-pose (5 s), then walking, arm raises, squats and rest: the demo's subject"
    ),
    "mixed": MotionInfo(_mixed, "a random session of many of the above, starting with an I-pose"),
}


def _params_of(func: Callable) -> dict[str, inspect.Parameter]:
    return {k: p for k, p in inspect.signature(func).parameters.items() if p.kind is inspect.Parameter.KEYWORD_ONLY}


def describe(name: str) -> str:
    """One line per parameter of generator ``name`` (name = default), after its description."""
    info = _lookup(name)
    params = ", ".join(f"{k}={p.default!r}" for k, p in _params_of(info.func).items())
    return f"{name}: {info.description}. Parameters: {params or 'none'}"


def _lookup(name: str) -> MotionInfo:
    if name not in MOTIONS:
        raise ValueError(f"unknown motion {name!r}; known motions: {', '.join(MOTIONS)}")
    return MOTIONS[name]


def make_subject(seed: int = 0, height_m: float | None = None) -> Subject:
    """The subject ``generate`` would use for ``seed`` (and ``height_m``)."""
    return random_subject(np.random.default_rng(seed), height_m)


def generate(
    name: str, seconds: float, rate_hz: float = 60.0, seed: int = 0, height_m: float | None = None, **params
) -> Motion:
    """A procedural motion of ``seconds`` s at ``rate_hz`` Hz, deterministic for (name, seed, params).

    name: a key of :data:`MOTIONS`; height_m: stature (m; drawn from the seed when None); params: the
    generator's keyword parameters (see :func:`describe`). Returns a :class:`Motion` (SMPL world,
    y up, facing +z at the start) with meta: generator, seed, params, subject.
    """
    info = _lookup(name)
    accepted = _params_of(info.func)
    unknown = sorted(set(params) - set(accepted))
    if unknown:
        raise ValueError(
            f"motion '{name}' has no parameter(s) {', '.join(unknown)}; accepted: {', '.join(accepted) or 'none'}"
        )
    rng = np.random.default_rng(seed)
    subject = random_subject(rng, height_m)
    m = info.func(subject, float(seconds), float(rate_hz), rng, **params)
    m.name = name
    m.meta.update({"generator": name, "seed": seed, "params": dict(params), "subject": asdict(subject)})
    return m


def session(
    segments: Sequence[tuple[str, float] | tuple[str, float, dict]],
    rate_hz: float = 60.0,
    seed: int = 0,
    height_m: float | None = None,
    name: str = "session",
) -> Motion:
    """Join named segments [(name, seconds[, params]), ...] for one subject into one continuous motion.

    Each segment gets its own random stream derived from ``seed``; meta['segments'] gives frame ranges.
    """
    rng = np.random.default_rng(seed)
    subject = random_subject(rng, height_m)
    parts = []
    for seg in segments:
        seg_name, seconds = seg[0], float(seg[1])
        params = dict(seg[2]) if len(seg) > 2 else {}
        info = _lookup(seg_name)
        unknown = sorted(set(params) - set(_params_of(info.func)))
        if unknown:
            raise ValueError(f"session segment '{seg_name}' has no parameter(s) {', '.join(unknown)}")
        part = info.func(subject, seconds, float(rate_hz), np.random.default_rng(rng.integers(2**63)), **params)
        part.name = seg_name
        parts.append(part)
    m = concatenate(parts, name=name)
    m.meta.update({"seed": seed, "subject": asdict(subject)})
    return m


__all__ = ["MOTIONS", "MotionInfo", "Subject", "describe", "generate", "make_subject", "random_subject", "session"]
