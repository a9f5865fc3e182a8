"""Standing upper-body exercises: arm raises (flexion), arm abductions, head turns, trunk bends.

All are hold–move–hold repetitions (profiles.repetition_profile) on top of the neutral stance with
the feet planted (standing.planted_motion), so they start and end in the neutral pose. Amplitudes
scale with the subject's amplitude factor and are capped inside the ranges of channels.RANGES_DEG.
Scapulohumeral rhythm: above ~60° of elevation the shoulder girdle (collar) rises by ~1° per 5° of arm
elevation; abduction above ~80° brings external rotation of the humerus (as people do to clear the
acromion).
"""

from __future__ import annotations

import numpy as np

from imocap.core.body.joints import JOINT_INDEX
from imocap.core.body.motion import Motion
from imocap.core.motion.profiles import repetition_profile
from imocap.core.motion.standing import n_frames, planted_motion
from imocap.core.motion.subject import Subject

_DEG = np.pi / 180.0

_SIDES = ("left", "right", "both", "alternate")


def _check_side(name: str, side: str) -> None:
    if side not in _SIDES:
        raise ValueError(f"{name}: side {side!r} is not one of {', '.join(_SIDES)}")


def _side_weights(side: str, profile: np.ndarray, index: np.ndarray):
    """(left [T], right [T]) activation of each arm for the side option (index: repetition of each frame)."""
    if side == "both":
        return profile, profile
    if side == "left":
        return profile, np.zeros_like(profile)
    if side == "right":
        return np.zeros_like(profile), profile
    left = (index % 2 == 0).astype(float)
    return profile * left, profile * (1.0 - left)


def _arm_motion(
    name: str,
    subject: Subject,
    seconds: float,
    rate_hz: float,
    rng: np.random.Generator,
    *,
    plane: str,
    amplitude_deg: float | None,
    side: str,
    period_s: float | None,
) -> Motion:
    _check_side(name, side)
    n = n_frames(seconds, rate_hz)
    t = np.arange(n) / rate_hz
    amp = (150.0 * subject.amplitude) if amplitude_deg is None else float(amplitude_deg)
    amp = float(np.clip(amp, 10.0, 170.0))
    period = (4.0 / subject.tempo) if period_s is None else float(period_s)
    lead = min(0.5, 0.1 * seconds)
    prof, index = repetition_profile(t, seconds, period, rng, amplitude_jitter=0.08, lead_s=lead, return_index=True)
    wl, wr = _side_weights(side, prof, index)
    ch: dict[str, np.ndarray] = {}
    for s, w in (("left", wl), ("right", wr)):
        elev = amp * w  # deg
        ch[f"{s}_shoulder_{plane}"] = elev * _DEG
        ch[f"{s}_collar_elevation"] = 0.2 * np.maximum(elev - 60.0, 0.0) * _DEG
        if plane == "abduction":
            ch[f"{s}_shoulder_rotation"] = -0.5 * np.maximum(elev - 80.0, 0.0) * _DEG  # external rotation
        else:
            ch[f"{s}_collar_protraction"] = 0.05 * elev * _DEG
    both = np.minimum(wl, wr) if side == "both" else np.zeros(n)
    ch["trunk_flexion"] = -4.0 * both * (amp / 150.0) * _DEG  # slight back extension with both arms up
    return planted_motion(name, subject, rate_hz, ch, n, meta={"side": side, "amplitude_deg": amp, "period_s": period})


def arm_raise(
    subject: Subject,
    seconds: float,
    rate_hz: float,
    rng: np.random.Generator,
    *,
    amplitude_deg: float | None = None,
    side: str = "both",
    period_s: float | None = None,
) -> Motion:
    """Arm raises forward (shoulder flexion) from hanging to ``amplitude_deg`` (default 150° × amplitude
    factor, capped at 170°), repeated every ``period_s`` (default 4 s / tempo); side: left, right, both,
    alternate."""
    return _arm_motion(
        "arm_raise",
        subject,
        seconds,
        rate_hz,
        rng,
        plane="flexion",
        amplitude_deg=amplitude_deg,
        side=side,
        period_s=period_s,
    )


def arm_abduction(
    subject: Subject,
    seconds: float,
    rate_hz: float,
    rng: np.random.Generator,
    *,
    amplitude_deg: float | None = None,
    side: str = "both",
    period_s: float | None = None,
) -> Motion:
    """Arm abductions sideways from hanging to ``amplitude_deg`` (default 150° × amplitude factor, capped
    at 170°), with external rotation above 80°; side: left, right, both, alternate."""
    return _arm_motion(
        "arm_abduction",
        subject,
        seconds,
        rate_hz,
        rng,
        plane="abduction",
        amplitude_deg=amplitude_deg,
        side=side,
        period_s=period_s,
    )


_HEAD_AXES = {"yaw": ("head_rotation", 70.0), "pitch": ("head_flexion", 40.0), "roll": ("head_lateral", 35.0)}


def head_turn(
    subject: Subject,
    seconds: float,
    rate_hz: float,
    rng: np.random.Generator,
    *,
    axis: str = "yaw",
    amplitude_deg: float | None = None,
    period_s: float | None = None,
) -> Motion:
    """Head turns to one side, back, to the other side, back (axis 'yaw'); nods ('pitch': down then up)
    or tilts ('roll'). amplitude_deg default: 70° yaw, 40° pitch, 35° roll × amplitude factor."""
    if axis not in _HEAD_AXES:
        raise ValueError(f"head_turn: axis {axis!r} is not one of {', '.join(_HEAD_AXES)}")
    channel, default = _HEAD_AXES[axis]
    lim = {"yaw": 80.0, "pitch": 60.0, "roll": 45.0}[axis]
    amp = float(np.clip(default * subject.amplitude if amplitude_deg is None else amplitude_deg, 5.0, lim))
    n = n_frames(seconds, rate_hz)
    t = np.arange(n) / rate_hz
    period = (2.5 / subject.tempo) if period_s is None else float(period_s)
    lead = min(0.5, 0.1 * seconds)
    prof, rep = repetition_profile(t, seconds, period, rng, amplitude_jitter=0.1, lead_s=lead, return_index=True)
    sign = np.where(rep % 2 == 0, 1.0, -1.0)
    if axis == "pitch":
        sign = np.where(rep % 2 == 0, 1.0, -0.6)  # nod forward further than back
    ch = {channel: amp * sign * prof * _DEG}
    return planted_motion("head_turn", subject, rate_hz, ch, n, meta={"axis": axis, "amplitude_deg": amp})


def trunk_bend(
    subject: Subject,
    seconds: float,
    rate_hz: float,
    rng: np.random.Generator,
    *,
    direction: str = "forward",
    amplitude_deg: float | None = None,
    period_s: float | None = None,
) -> Motion:
    """Trunk bends with the head in line with the spine (thesis §5.5.1's trunk calibration movement).

    direction 'forward': flexion shared by the hips (pelvis tilts forward, ~55 %) and the spine, the
    hips moving back over the feet for balance; 'side': lateral bends alternating left/right; 'twist':
    axial trunk rotations alternating. amplitude_deg default: 80° forward (total trunk inclination),
    30° side, 35° twist, × amplitude factor.
    """
    defaults = {"forward": 80.0, "side": 30.0, "twist": 35.0}
    if direction not in defaults:
        raise ValueError(f"trunk_bend: direction {direction!r} is not one of {', '.join(defaults)}")
    lim = {"forward": 110.0, "side": 35.0, "twist": 45.0}[direction]
    amp = float(np.clip(defaults[direction] * subject.amplitude if amplitude_deg is None else amplitude_deg, 5.0, lim))
    n = n_frames(seconds, rate_hz)
    t = np.arange(n) / rate_hz
    period = (4.0 / subject.tempo) if period_s is None else float(period_s)
    lead = min(0.5, 0.1 * seconds)
    prof, rep = repetition_profile(t, seconds, period, rng, amplitude_jitter=0.08, lead_s=lead, return_index=True)
    shift = np.zeros((n, 3))
    ch: dict[str, np.ndarray] = {}
    if direction == "forward":
        total = amp * prof * _DEG
        tilt = 0.55 * total
        ch["pelvis_tilt"] = tilt
        ch["trunk_flexion"] = 0.45 * total
        # Pelvis pivots about the hip joints (which move back and down a little for balance).
        hip_y = subject.offsets[JOINT_INDEX["left_hip"], 1]  # hip joints sit below the pelvis joint
        shift[:, 1] = hip_y * (1.0 - np.cos(tilt)) - 0.01 * subject.height_m * prof
        shift[:, 2] = -hip_y * np.sin(tilt) - 0.07 * subject.height_m * np.sin(tilt)
        ch["left_shoulder_flexion"] = ch["right_shoulder_flexion"] = 0.3 * total  # arms hang toward the floor
    else:
        sign = np.where(rep % 2 == 0, 1.0, -1.0)
        ch["trunk_lateral" if direction == "side" else "trunk_rotation"] = amp * sign * prof * _DEG
    return planted_motion(
        "trunk_bend", subject, rate_hz, ch, n, pelvis_shift=shift, meta={"direction": direction, "amplitude_deg": amp}
    )
