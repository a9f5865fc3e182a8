"""Resolve a motion given by name (procedural) or by file (real mocap) into a Motion."""

from __future__ import annotations

from pathlib import Path

from imocap.core.body.motion import Motion

MOCAP_SUFFIXES = (".amc", ".bvh", ".amc.xz", ".bvh.xz")


class MotionSourceError(ValueError):
    """A motion spec is neither a known procedural motion nor a readable mocap file."""


def load_motion_source(
    spec: str | Path | Motion,
    seconds: float | None = None,
    rate_hz: float = 60.0,
    seed: int = 0,
    height_m: float | None = None,
) -> Motion:
    """A Motion from a procedural name (``walk``), a mocap file (``.amc``/``.bvh``, optionally ``.xz``)
    or a Motion (returned as is).

    seconds: length of a procedural motion (default 10 s), or the first ``seconds`` of a file;
    rate_hz: frame rate (files are resampled to it); seed: procedural randomness; height_m: stature.
    """
    if isinstance(spec, Motion):
        return spec
    text = str(spec)
    if text.lower().endswith(MOCAP_SUFFIXES) or Path(text).exists():
        from imocap.core.mocap import load_motion

        if not Path(text).exists():
            raise MotionSourceError(f"motion file {text} does not exist")
        motion = load_motion(text, rate_hz=rate_hz, height_m=height_m)
        if seconds is not None:
            motion = motion.slice(0, min(motion.n_frames, int(round(seconds * motion.rate_hz))))
        return motion
    from imocap.core import motion as procedural

    if text not in procedural.MOTIONS:
        known = ", ".join(sorted(procedural.MOTIONS))
        raise MotionSourceError(f"unknown motion '{text}': use a procedural name ({known}) or a .amc/.bvh file")
    return procedural.generate(
        text, 10.0 if seconds is None else seconds, rate_hz=rate_hz, seed=seed, height_m=height_m
    )
