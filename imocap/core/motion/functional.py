"""The anatomical calibration sequence of thesis §5.5.1: static I-pose, then functional movements.

Step 1 is a static zero pose (the I-pose, 1–2 s). Step 2 is a rotation of each limb in a plane about a
fixed axis: "for each of his leg, he performs a rotation of straight leg at hip joint from a flexion to
extension. Similarly for each arm, a rotation of straight arm is performed at shoulder joint from back
to front. For head and extended torso, the subject simply bends forward while head is in-line with
spine." We add a closing I-pose (the thesis re-detects the zero pose later for drift correction).
The result's meta['segments'] names each part (i_pose, leg_swing_left, …) with its frame range, so
calibration code and tests can find the static and functional windows.
"""

from __future__ import annotations

import numpy as np

from imocap.core.body.joints import JOINT_INDEX
from imocap.core.body.motion import Motion
from imocap.core.motion.profiles import keyframes
from imocap.core.motion.session import concatenate
from imocap.core.motion.standing import i_pose, n_frames, planted_motion
from imocap.core.motion.subject import Subject
from imocap.core.motion.upper_body import trunk_bend

_DEG = np.pi / 180.0
#: Shortest back-and-forth swing (s): fewer repetitions rather than faster ones when time is short.
MIN_SWING_PERIOD_S = 1.8


def _swing_keys(reps: int, period: float, lo: float, hi: float, lead: float, settle: float):
    """Key times/values: 0 → lo → hi → lo → … → hi → 0, one back-and-forth per period."""
    times, values = [0.0, lead], [0.0, 0.0]
    t = lead
    for _ in range(reps):
        times += [t + 0.25 * period, t + 0.75 * period]
        values += [lo, hi]
        t += period
    times += [t, t + settle]
    values += [0.0, 0.0]
    return times, values


def leg_swing(
    subject: Subject, seconds: float, rate_hz: float, rng: np.random.Generator, *, side: str = "left", reps: int = 3
) -> Motion:
    """Straight-leg swings at the hip (extension ~15° to flexion ~35°) of ``side`` while standing on the
    other leg: the pelvis shifts over the stance foot and hikes on the swing side for clearance."""
    if side not in ("left", "right"):
        raise ValueError(f"leg_swing: side {side!r} is not left or right")
    stance = "right" if side == "left" else "left"
    n = n_frames(seconds, rate_hz)
    t = np.arange(n) / rate_hz
    shift_s = min(0.8, 0.15 * seconds)
    reps = max(1, min(reps, int((seconds - 2 * shift_s - 0.4) / MIN_SWING_PERIOD_S)))
    period = max((seconds - 2 * shift_s - 0.4) / reps, 0.8)
    amp = float(np.clip(subject.amplitude, 0.7, 1.2))
    times, values = _swing_keys(reps, period, -15.0 * amp, 35.0 * amp, shift_s + 0.2, shift_s)
    times = np.array(times) * min(1.0, (seconds - 0.05) / times[-1])
    hip = keyframes(t, times, np.array(values) * _DEG)
    # Weight shift over the stance foot (lateral), held while swinging.
    w = keyframes(t, [0.0, shift_s, times[-2], times[-1]], [0.0, 1.0, 1.0, 0.0])
    s = 1.0 if side == "left" else -1.0
    hip_x = abs(subject.offsets[JOINT_INDEX["left_hip"], 0])
    shift = np.zeros((n, 3))
    shift[:, 0] = -s * 0.7 * hip_x * w  # toward the stance side
    ch = {
        "pelvis_obliquity": s * 5.0 * _DEG * w,  # swing side up
        f"{side}_hip_flexion": hip,
        f"{side}_knee_flexion": 20.0 * _DEG * w,
        f"{side}_hip_abduction": -4.0 * _DEG * w,  # keep the swinging leg under the hip
        # keep the swinging foot near level (toes do not dig in when the leg swings back)
        f"{side}_ankle_dorsiflexion": 0.8 * (20.0 * _DEG * w - hip),
        f"{stance}_shoulder_abduction": 10.0 * _DEG * w,  # balance
        f"{side}_shoulder_abduction": 10.0 * _DEG * w,
    }
    return planted_motion(
        f"leg_swing_{side}",
        subject,
        rate_hz,
        ch,
        n,
        pelvis_shift=shift,
        free=(side,),
        meta={"side": side, "reps": reps},
    )


def arm_swing(
    subject: Subject, seconds: float, rate_hz: float, rng: np.random.Generator, *, side: str = "left", reps: int = 3
) -> Motion:
    """Straight-arm swings at the shoulder from back (extension ~30°) to front (flexion ~90°) of ``side``."""
    if side not in ("left", "right"):
        raise ValueError(f"arm_swing: side {side!r} is not left or right")
    n = n_frames(seconds, rate_hz)
    t = np.arange(n) / rate_hz
    reps = max(1, min(reps, int((seconds - 0.8) / MIN_SWING_PERIOD_S)))
    period = max((seconds - 0.8) / reps, 0.8)
    amp = float(np.clip(subject.amplitude, 0.7, 1.2))
    times, values = _swing_keys(reps, period, -30.0 * amp, 90.0 * amp, 0.3, 0.5)
    times = np.array(times) * min(1.0, (seconds - 0.05) / times[-1])
    flex = keyframes(t, times, np.array(values) * _DEG)
    straight = keyframes(t, [0.0, 0.3, times[-2], times[-1]], [0.0, 1.0, 1.0, 0.0])
    ch = {
        f"{side}_shoulder_flexion": flex,
        f"{side}_elbow_flexion": -subject.elbow_rest_deg * _DEG * straight,  # straight arm
    }
    return planted_motion(f"arm_swing_{side}", subject, rate_hz, ch, n, meta={"side": side, "reps": reps})


def functional_calibration(
    subject: Subject,
    seconds: float,
    rate_hz: float,
    rng: np.random.Generator,
    *,
    static_s: float = 2.0,
    reps: int = 3,
) -> Motion:
    """I-pose (static_s), left/right straight-leg swings, left/right straight-arm swings, two forward
    trunk bends with the head in line, I-pose again. ``seconds`` is shared out: the moving parts get
    what remains after the two static poses (at least ~12 s are needed for a sensible sequence)."""
    moving = seconds - 2 * static_s
    if moving < 6.0:
        raise ValueError(f"functional_calibration: {seconds} s is too short; give at least {2 * static_s + 6:.0f} s")
    share = {"leg": 0.22, "arm": 0.16, "trunk": 0.24}
    parts = [
        i_pose(subject, static_s, rate_hz, rng),
        leg_swing(subject, share["leg"] * moving, rate_hz, rng, side="left", reps=reps),
        leg_swing(subject, share["leg"] * moving, rate_hz, rng, side="right", reps=reps),
        arm_swing(subject, share["arm"] * moving, rate_hz, rng, side="left", reps=reps),
        arm_swing(subject, share["arm"] * moving, rate_hz, rng, side="right", reps=reps),
        trunk_bend(subject, share["trunk"] * moving, rate_hz, rng, direction="forward", amplitude_deg=60.0),
        i_pose(subject, static_s, rate_hz, rng),
    ]
    parts[-2].name = "trunk_flexion"
    parts[0].name = parts[-1].name = "i_pose"
    m = concatenate(parts, name="functional_calibration", blend_s=0.0)
    m.meta["height_m"] = subject.height_m
    return m
