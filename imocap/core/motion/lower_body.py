"""Lower-body exercises with planted feet: squats, sit-to-stand, lunges.

The pelvis (hip-joint centre) follows a keyframed path and the legs are solved by inverse
kinematics (standing.planted_motion), so the feet never slide and the knees, hips and ankles come out
of the geometry. Trunk lean and arm counterbalance follow the depth, as people keep their centre of
mass over the feet. Depth and tempo scale with the subject; the generated angles stay inside
channels.RANGES_DEG (tested).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, filtfilt

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_INDEX
from imocap.core.body.motion import Motion
from imocap.core.motion.leg_ik import ankle_for_foot
from imocap.core.motion.profiles import keyframes, min_jerk, repetition_profile
from imocap.core.motion.standing import n_frames, neutral_stance, planted_motion
from imocap.core.motion.subject import Subject

_DEG = np.pi / 180.0


def _leg_lengths(subject: Subject) -> tuple[float, float]:
    off = subject.offsets
    return float(np.linalg.norm(off[JOINT_INDEX["left_knee"]])), float(np.linalg.norm(off[JOINT_INDEX["left_ankle"]]))


def _pivot_shift(subject: Subject, tilt: np.ndarray) -> np.ndarray:
    """[T, 3] root displacement that keeps the hip joints in place while the pelvis tilts by ``tilt`` rad."""
    hip_y = subject.offsets[JOINT_INDEX["left_hip"], 1]
    out = np.zeros((len(tilt), 3))
    out[:, 1] = hip_y * (1.0 - np.cos(tilt))
    out[:, 2] = -hip_y * np.sin(tilt)
    return out


def max_root_height(
    subject: Subject, q_root: np.ndarray, root_pos: np.ndarray, feet: dict, knee_min: float
) -> np.ndarray:
    """[T] m: the highest root (pelvis) height at which both ankles are reachable with knees flexed ≥ knee_min rad.

    q_root: [T, 4] root rotation; root_pos: [T, 3] m (only x, z are used); feet: side → (ankle [T, 3], q).
    """
    l1, l2 = _leg_lengths(subject)
    L = np.sqrt(l1**2 + l2**2 + 2 * l1 * l2 * np.cos(knee_min))
    best = np.full(len(root_pos), np.inf)
    for side, (ankle, _) in feet.items():
        hip_rel = rot.rotate(q_root, subject.offsets[JOINT_INDEX[f"{side}_hip"]])
        dxz2 = (ankle[:, 0] - root_pos[:, 0] - hip_rel[:, 0]) ** 2 + (ankle[:, 2] - root_pos[:, 2] - hip_rel[:, 2]) ** 2
        best = np.minimum(best, ankle[:, 1] - hip_rel[:, 1] + np.sqrt(np.maximum(L**2 - dxz2, 0.0)))
    return best


def _lowpass(x: np.ndarray, rate_hz: float, cutoff_hz: float) -> np.ndarray:
    """Zero-phase 2nd-order Butterworth low-pass of x [T] (unchanged when too short or cutoff too high)."""
    if len(x) <= 12 or cutoff_hz >= 0.45 * rate_hz:
        return x
    b, a = butter(2, cutoff_hz / (0.5 * rate_hz))
    return filtfilt(b, a, x, padtype="constant")


def squat(
    subject: Subject,
    seconds: float,
    rate_hz: float,
    rng: np.random.Generator,
    *,
    depth: float | None = None,
    period_s: float | None = None,
    arms_forward: bool = True,
) -> Motion:
    """Body-weight squats, feet flat: depth 0–1 (1 ≈ thighs horizontal; default 0.75 × amplitude factor,
    capped at 1), period_s per repetition (default 3.5 s / tempo), arms raised forward for balance."""
    l1, l2 = _leg_lengths(subject)
    depth = float(np.clip(0.75 * subject.amplitude if depth is None else depth, 0.05, 1.0))
    n = n_frames(seconds, rate_hz)
    t = np.arange(n) / rate_hz
    period = (3.5 / subject.tempo) if period_s is None else float(period_s)
    prof = repetition_profile(t, seconds, period, rng, amplitude_jitter=0.06, lead_s=min(0.5, 0.1 * seconds))
    d = depth * prof
    # Hip centre: down by up to ~0.8·thigh at depth 1 (thigh near horizontal), back to keep the CoM over the feet.
    drop = 0.8 * l1 * d
    back = 0.55 * l1 * d
    tilt = 40.0 * _DEG * d
    shift = _pivot_shift(subject, tilt)
    shift[:, 1] -= drop
    shift[:, 2] -= back
    ch = {"pelvis_tilt": tilt, "trunk_flexion": 12.0 * _DEG * d, "head_flexion": -25.0 * _DEG * d}
    if arms_forward:
        for s in ("left", "right"):
            ch[f"{s}_shoulder_flexion"] = 85.0 * _DEG * d
    return planted_motion(
        "squat", subject, rate_hz, ch, n, pelvis_shift=shift, meta={"depth": depth, "period_s": period}
    )


def sit_to_stand(
    subject: Subject,
    seconds: float,
    rate_hz: float,
    rng: np.random.Generator,
    *,
    seat_height_m: float | None = None,
    seated_s: float = 1.5,
    standing_s: float = 1.0,
) -> Motion:
    """Repeated sit-down and stand-up from a chair, feet flat (the five-times sit-to-stand test).

    seat_height_m: height of the hip joints when seated (default: knee height, thighs horizontal);
    seated_s / standing_s: pauses. Standing up: trunk lean forward (~35° pelvis + 15° spine) with the
    hips still on the seat, seat-off as the hips move forward over the feet, then extension; sitting
    reverses it. Starts and ends standing.
    """
    l1, l2 = _leg_lengths(subject)
    neutral = neutral_stance(subject)
    hip_j = JOINT_INDEX["left_hip"]
    hip_h = neutral["pos"][hip_j][1]
    ankle_h = neutral["pos"][JOINT_INDEX["left_ankle"]][1]
    seat = ankle_h + l2 * np.cos(8 * _DEG) if seat_height_m is None else float(seat_height_m)
    if not ankle_h + 0.45 * l2 <= seat <= hip_h - 0.05:
        lo, hi = ankle_h + 0.45 * l2, hip_h - 0.05
        raise ValueError(f"sit_to_stand: seat_height_m {seat:.2f} m is not between {lo:.2f} and {hi:.2f} m")
    drop = hip_h - seat
    # Seated hips sit back from the ankles by the horizontal thigh length.
    back = np.sqrt(max(l1**2 - 0.0, 0.0)) * 0.95
    tempo = subject.tempo
    rise = [0.0, 0.8 / tempo, 0.6 / tempo, 0.8 / tempo]  # lean, seat-off, extend
    # Key poses (dz, dy, pelvis tilt, trunk flexion) relative to the neutral stance.
    seated = (-back, -drop, -5 * _DEG, 0.0)
    lean = (-back + 0.04, -drop, 30 * _DEG, 15 * _DEG)
    seat_off = (-0.45 * back, -0.6 * drop, 30 * _DEG, 12 * _DEG)
    stand = (0.0, 0.0, 0.0, 0.0)
    cycle_up = [seated, lean, seat_off, stand]
    cycle_down = [stand, seat_off, lean, seated]
    times, values = [0.0], [stand]
    t_cur = min(0.5, 0.1 * seconds)
    times.append(t_cur)
    values.append(stand)
    down_d = [0.0, 0.9 / tempo, 0.6 / tempo, 0.7 / tempo]
    while True:
        dur = sum(down_d) + seated_s + sum(rise) + standing_s
        if t_cur + dur > seconds - 0.3 and len(times) > 2:
            break
        for dt, v in zip(down_d[1:], cycle_down[1:], strict=True):
            t_cur += dt
            times.append(t_cur)
            values.append(v)
        t_cur += seated_s
        times.append(t_cur)
        values.append(seated)
        for dt, v in zip(rise[1:], cycle_up[1:], strict=True):
            t_cur += dt
            times.append(t_cur)
            values.append(v)
        t_cur += standing_s
        times.append(t_cur)
        values.append(stand)
    span = times[-1]
    if span > seconds:  # one repetition longer than asked: compress it
        times = [x * (seconds - 0.01) / span for x in times]
    n = n_frames(seconds, rate_hz)
    t = np.arange(n) / rate_hz
    k = keyframes(t, times, np.array(values))
    tilt = k[:, 2]
    shift = _pivot_shift(subject, tilt)
    shift[:, 2] += k[:, 0]
    shift[:, 1] += k[:, 1]
    ch = {"pelvis_tilt": tilt, "trunk_flexion": k[:, 3], "head_flexion": -0.5 * (tilt + k[:, 3])}
    reps = sum(1 for v in values if v is seated)
    return planted_motion(
        "sit_to_stand", subject, rate_hz, ch, n, pelvis_shift=shift, meta={"seat_height_m": seat, "repetitions": reps}
    )


def lunge(
    subject: Subject,
    seconds: float,
    rate_hz: float,
    rng: np.random.Generator,
    *,
    step_m: float | None = None,
    depth: float | None = None,
    side: str = "alternate",
    period_s: float | None = None,
) -> Motion:
    """Forward lunges: step forward, lower the back knee toward the floor, rise, step back.

    step_m: step length (default 0.38 × stature × amplitude factor); depth 0–1 (default 0.8): how far the
    pelvis drops (1 ≈ back knee near the floor); side: 'left', 'right' (the stepping leg) or 'alternate';
    period_s: per lunge (default 4 s / tempo). The back heel rises (to 60°, toes flat) as the back leg
    bends; the pelvis goes lower than ``depth`` asks where the legs could not otherwise reach the feet.
    """
    if side not in ("left", "right", "alternate"):
        raise ValueError(f"lunge: side {side!r} is not one of left, right, alternate")
    l1, l2 = _leg_lengths(subject)
    step = float(
        np.clip(0.38 * subject.height_m * subject.amplitude if step_m is None else step_m, 0.15, 0.5 * subject.height_m)
    )
    depth = float(np.clip(0.8 if depth is None else depth, 0.05, 1.0))
    n = n_frames(seconds, rate_hz)
    t = np.arange(n) / rate_hz
    period = (4.0 / subject.tempo) if period_s is None else float(period_s)
    lead = min(0.5, 0.1 * seconds)
    # One lunge: step (0–0.25), lower (0.25–0.45), hold (0.45–0.55), rise (0.55–0.75), step back (0.75–1).
    reps = max(1, int(round((seconds - 2 * lead) / period)))
    period = (seconds - 2 * lead) / reps
    u = np.clip((t - lead) / period, 0.0, reps - 1e-9)
    rep = np.floor(u).astype(int)
    ph = np.where((t >= lead) & (t <= seconds - lead), u - rep, 0.0)
    stepping = np.array(
        ["left" if (side == "left" or (side == "alternate" and r % 2 == 0)) else "right" for r in range(reps)]
    )
    step_side = stepping[rep]
    out_f = min_jerk(ph / 0.25)  # stepping foot forward
    back_f = 1.0 - min_jerk((ph - 0.75) / 0.25)  # and back
    foot_frac = np.where(ph < 0.5, out_f, back_f)
    low = np.where(ph < 0.5, min_jerk((ph - 0.25) / 0.2), 1.0 - min_jerk((ph - 0.55) / 0.2))
    neutral = neutral_stance(subject)
    feet, toes = {}, {}
    drop = depth * 0.8 * l2 * low
    for s in ("left", "right"):
        a = JOINT_INDEX[f"{s}_ankle"]
        ankle0, q0 = neutral["pos"][a], neutral["q_world"][a]
        is_front = step_side == s
        fwd = np.where(is_front, foot_frac * step, 0.0)
        lift = np.where(is_front, 0.035 * subject.height_m * np.sin(np.pi * foot_frac) ** 2, 0.0)
        # Back foot: heel rises about the ball as the back knee lowers.
        pitch = np.where(~is_front, 60.0 * _DEG * (0.5 * foot_frac + 0.5 * low), 0.0)  # weight moves forward
        toes[s] = -pitch  # toes stay flat on the floor
        q_foot = rot.mul(rot.from_rotvec(np.stack([pitch, 0 * pitch, 0 * pitch], -1)), q0)
        ball0 = ankle0 + rot.rotate(q0, subject.offsets[JOINT_INDEX[f"{s}_foot"]])
        ball = np.broadcast_to(ball0, (n, 3)).copy()
        ball[:, 2] += fwd
        ball[:, 1] += lift
        feet[s] = (ankle_for_foot(ball, q_foot, subject.offsets, s), q_foot)
    shift = np.zeros((n, 3))
    shift[:, 2] = 0.4 * foot_frac * step
    # Pelvis height: the lunge's drop, lowered further (smoothly) where the legs would otherwise have to
    # straighten beyond their relaxed knee flexion to reach the feet.
    root_n = neutral["root_pos"]
    root_xz = np.broadcast_to(root_n, (n, 3)) + shift
    reach = max_root_height(subject, rot.identity((n,)), root_xz, feet, subject.knee_rest_deg * _DEG)
    excess = np.maximum(root_n[1] - drop - reach, 0.0)
    shift[:, 1] = -drop - 1.1 * _lowpass(excess, rate_hz, 2.0)
    ch = {"trunk_flexion": 5.0 * _DEG * low}
    return planted_motion(
        "lunge",
        subject,
        rate_hz,
        ch,
        n,
        pelvis_shift=shift,
        feet=feet,
        toes=toes,
        meta={"step_m": step, "depth": depth, "side": side, "repetitions": reps},
    )
