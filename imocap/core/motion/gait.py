"""Walking from footholds: the pelvis travels at the requested speed, the feet step, the legs follow by IK.

How the walk is made, per stride of period T = 120 / cadence (s):

* **Pelvis path.** The root moves along the heading at ``speed·a(t)`` (a: 0→1→0 gait initiation and
  termination envelope) with the ±4 % step-frequency speed fluctuation of real walking, swaying
  ±2.5 cm toward the stance foot. Its height follows a smooth step-frequency bob, highest at
  mid-stance, fitted under the highest the legs allow (stance ankles and the reaching terminal-swing
  ankle within reach with the knee flexed at least its relaxed angle): the vertical bob (~2 cm at
  0.8 m/s, ~4–5 cm at 1.3 m/s) comes from the leg geometry, as in the inverted-pendulum gait.
* **Footholds.** Each foot's k-th stance starts at heel strike t_k = t0 + k·T (right lags by T/2); its
  foothold is where the pelvis will be FOOTHOLD_LEAD·T later, beside the path at the neutral stance width. So
  step length = speed × step time exactly, and when the speed is 0 the feet simply stand.
* **Stance foot** (phase 0 to the duty factor β ≈ 0.6): heel rocker (toes up ~18° rolling down about
  the heel), foot flat, then heel rise about the ball to ~40° at toe-off, toes staying flat on the
  floor (the SMPL toe joint extends). The contact point never slides.
* **Swing foot** (β to 1): minimum-jerk from the toe-off pose to the next heel-strike pose, lifted by a
  clearance bump early in swing; bump and foot pitch scale with the step length, so small first and
  last steps are small.
* **Legs** by analytic IK (leg_ik.py); **upper body** by channels: pelvis rotation (±4°), obliquity
  (±4°) and tilt, thorax counter-rotation, arm swing opposite to the legs (~±12° shoulder, elbow more
  flexed in forward swing), head kept facing forward and level.

Measured (``generate("walk", 12, seed=0, speed_m_s=1.3, height_m=1.75)``, 5 % bins of the steady
strides, tests/core/motion/test_gait.py::test_walk_is_close_to_normative_curves): hip about +30° at
heel strike to −16° in pre-swing and +40° in terminal swing; knee 13–24° in stance, 65° peak in swing;
ankle up to +19° in terminal stance, −25° just after toe-off; pelvis bob ~3.5 cm. Against normative
curves (Winter; hip shifted by −8° for the pelvic tilt that clinical hip angles include) the RMS
difference over hip, knee and ankle is 14.6° at 0.8 m/s, 16.6° at 1.3 m/s and 22.3° at 1.6 m/s: stance
knee flexion is larger than normal (no toe rocker, pelvis drop at double support) and grows with speed.
Very long slow steps (> ~0.42 × stature below ~90 steps/min) sink the pelvis and flex the stance knee
further.

Cadence, when not given: (75 + 28·v) steps/min × √(1.75 m / height) — about 111 steps/min at 1.3 m/s
for a 1.75 m adult, within the range reported for comfortable walking. Stride-to-stride variability:
±1 % cadence, ±3 % arm swing, smooth (0.1–0.5 Hz).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d
from scipy.signal import butter, filtfilt

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_INDEX
from imocap.core.body.motion import Motion
from imocap.core.motion import channels as C
from imocap.core.motion.ground import contact_points
from imocap.core.motion.profiles import envelope, min_jerk, smooth_noise
from imocap.core.motion.standing import merged, n_frames, neutral_stance, reach_correction, solve_legs
from imocap.core.motion.subject import Subject

_DEG = np.pi / 180.0

#: Heel-strike foot pitch (toes up) and toe-off foot pitch (heel up) at the nominal step length, rad.
HEEL_STRIKE_PITCH = -18.0 * _DEG
TOE_OFF_PITCH = 60.0 * _DEG
#: Swing clearance bump of the ankle (m per m of stature) at the nominal step length.
SWING_LIFT = 0.035
#: Phases (fraction of the cycle) where the foot becomes flat and where the heel starts to rise.
FOOT_FLAT_PHASE = 0.08
#: Heel rise follows y**RISE_EXPONENT (y: 0→1 from heel rise to toe-off): slow start, fast toe-off.
RISE_EXPONENT = 2.5
HEEL_RISE_PHASE = 0.33
#: A stance foot is planted where the pelvis will be this fraction of a stride after heel strike, so at
#: double support the pelvis is midway between the feet.
FOOTHOLD_LEAD = 0.2
#: Extra pelvis lowering at mid-stance (m per m of stature): stance-knee flexion of ~10°.
MIDSTANCE_DIP = 0.002
#: Horizontal heel speed at heel strike, as a fraction of walking speed (~0.6: Winter 1992 reports
#: ~0.9 m/s at ~1.4 m/s).
HEEL_CONTACT_SPEED = 0.4
#: Swing progress after which the swing leg reaches for the next foothold and limits the pelvis height.
TERMINAL_SWING = 0.7
#: Fastest walk generated (m/s).
MAX_SPEED_M_S = 1.8
#: Largest ankle dorsiflexion (rad) in stance before the heel is made to rise (normal gait peaks ~10–15°).
MAX_STANCE_DORSIFLEXION = 15.0 * _DEG
#: Shortest gait initiation / termination (s); shorter walks walk slower instead.
MIN_RAMP_S = 1.0
#: Ankle dorsiflexion (rad) the swinging foot hangs at in mid-swing (toe clearance).
SWING_DORSIFLEXION = 3.0 * _DEG
#: Knee flexion (rad) below which a swing foot target is pulled softly toward the hip (the swing leg
#: is never locked straight; the pelvis height is set by the stance legs only).
SWING_SOFT_KNEE = 12.0 * _DEG


def default_cadence(speed_m_s: float, height_m: float) -> float:
    """Comfortable-walking cadence (steps/min) for a speed (m/s) and stature (m); see module docstring."""
    return (75.0 + 28.0 * speed_m_s) * np.sqrt(1.75 / height_m)


def heel_rise_phase(speed_m_s: float) -> float:
    """Phase of heel rise: HEEL_RISE_PHASE at 1 m/s, earlier when faster (0.06 per m/s), within 0.25–0.4
    (Perry & Burnfield: terminal stance, with heel rise, from ~31 % of the cycle)."""
    return float(np.clip(HEEL_RISE_PHASE - 0.06 * (speed_m_s - 1.0), 0.25, 0.4))


def duty_factor(speed_m_s: float) -> float:
    """Stance fraction of the gait cycle: 0.6 at 1 m/s, 0.58 at 1.5 m/s (shorter stance when faster)."""
    return float(np.clip(0.60 - 0.04 * (speed_m_s - 1.0), 0.55, 0.64))


def _interp_path(t_query: np.ndarray, t: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Path [T, D] sampled at times t, linearly interpolated at t_query (held beyond the ends)."""
    return np.stack([np.interp(t_query, t, path[:, i]) for i in range(path.shape[1])], -1)


def _rot_y(angle: np.ndarray) -> np.ndarray:
    a = np.asarray(angle, dtype=float)
    return rot.from_rotvec(np.stack([np.zeros_like(a), a, np.zeros_like(a)], -1))


def _rot_x(angle: np.ndarray) -> np.ndarray:
    a = np.asarray(angle, dtype=float)
    return rot.from_rotvec(np.stack([a, np.zeros_like(a), np.zeros_like(a)], -1))


def _foot_track(
    side: str,
    t: np.ndarray,
    t0: float,
    stride_s: float,
    beta: float,
    path_xz: np.ndarray,
    heading: np.ndarray,
    neutral: dict,
    subject: Subject,
    step_nominal: float,
    gait_amp: np.ndarray,
    boost: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Ankle target [T, 3], foot orientation [T, 4], toe-joint pitch [T] rad, phase [T] of one foot,
    swing progress [T] (0–1 in swing, −1 in stance) and step excursion [T] (0 standing, 1 full stride).
    boost: [T] rad extra heel rise in mid/terminal stance (faded out before toe-off), see walk()."""
    off = subject.offsets
    ankle_j, foot_j = JOINT_INDEX[f"{side}_ankle"], JOINT_INDEX[f"{side}_foot"]
    joints, local = contact_points(off, subject.pelvis_height_m)
    heel_local = local[list(joints).index(ankle_j)]  # the heel is the contact point held by the ankle
    ball_local = off[foot_j]
    q_n = neutral["q_world"][ankle_j]  # neutral foot orientation (≈ identity)
    rel = neutral["pos"][ankle_j] - neutral["root_pos"]  # ankle relative to root, neutral stance
    cyc = np.floor((t - t0) / stride_s)
    phase = (t - t0) / stride_s - cyc

    def foothold(k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat-foot ankle position [.., 3] and yaw [..] of stance k."""
        tk = t0 + k * stride_s + FOOTHOLD_LEAD * stride_s
        p = _interp_path(tk, t, path_xz)
        yaw = np.interp(tk, t, heading)
        c, s = np.cos(yaw), np.sin(yaw)
        x = p[..., 0] + c * rel[0] + s * rel[2]
        z = p[..., 1] - s * rel[0] + c * rel[2]
        return np.stack([x, np.full_like(x, neutral["pos"][ankle_j][1]), z], -1), yaw

    A_k, yaw_k = foothold(cyc)
    A_n, yaw_n = foothold(cyc + 1)
    A_p, _ = foothold(cyc - 1)
    # Step-length scale of the excursions: this stride against the nominal stride.
    rho_now = np.clip(np.linalg.norm((A_n - A_k)[:, [0, 2]], axis=-1) / (2 * step_nominal), 0.0, 1.0)
    rho_prev = np.clip(np.linalg.norm((A_k - A_p)[:, [0, 2]], axis=-1) / (2 * step_nominal), 0.0, 1.0)

    def orient(yaw, pitch):
        return rot.mul(rot.mul(_rot_y(yaw), _rot_x(pitch)), q_n)

    q_flat_k = orient(yaw_k, np.zeros_like(yaw_k))
    heel_k = A_k + rot.rotate(q_flat_k, heel_local)
    ball_k = A_k + rot.rotate(q_flat_k, ball_local)

    # Stance: heel rocker, flat foot, heel rise about the ball (accelerating into toe-off).
    # Foot excursions fade with the gait envelope (no heel rise while standing still).
    p_hs = HEEL_STRIKE_PITCH * rho_prev * gait_amp
    p_to = TOE_OFF_PITCH * rho_now * gait_amp
    hr = heel_rise_phase(2.0 * step_nominal / stride_s)  # step length / step time = speed
    rise_s = (beta - hr) * stride_s
    y_rise = np.clip((phase - hr) / (beta - hr), 0.0, 1.0)
    pitch = np.where(
        phase < FOOT_FLAT_PHASE,
        p_hs * (1.0 - min_jerk(phase / FOOT_FLAT_PHASE)),
        np.where(phase < hr, 0.0, p_to * y_rise**RISE_EXPONENT),
    )
    if boost is not None:
        fade = min_jerk((phase - FOOT_FLAT_PHASE) / 0.05) * (1.0 - min_jerk((phase - (beta - 0.1)) / 0.1))
        pitch = pitch + np.where((phase >= FOOT_FLAT_PHASE) & (phase < beta), boost * fade, 0.0)
    q_foot = orient(yaw_k, pitch)
    ankle_heel = heel_k - rot.rotate(q_foot, heel_local)
    ankle_ball = ball_k - rot.rotate(q_foot, ball_local)
    ankle = np.where((phase < FOOT_FLAT_PHASE)[:, None], ankle_heel, ankle_ball)
    toe = np.where(phase >= FOOT_FLAT_PHASE, -pitch, 0.0)  # toes stay flat whenever the heel is up

    # Swing (overrides where phase ≥ β): quintic Hermite curves from the toe-off state (position and
    # velocity of the heel rise) to heel strike on foothold k+1 (landing at HEEL_CONTACT_SPEED·v).
    sw = phase >= beta
    swing_s = (1.0 - beta) * stride_s
    x = np.clip((phase - beta) / (1.0 - beta), 0.0, 1.0)
    rate_to = RISE_EXPONENT * p_to / rise_s  # rad/s, foot pitch rate at toe-off
    q_to = orient(yaw_k, p_to)
    a_to = ball_k - rot.rotate(q_to, ball_local)
    eps = 1e-4
    v_to = (a_to - (ball_k - rot.rotate(orient(yaw_k, p_to - eps), ball_local))) / eps * rate_to[:, None]
    p_hs_next = HEEL_STRIKE_PITCH * rho_now * gait_amp
    q_flat_n = orient(yaw_n, np.zeros_like(yaw_n))
    heel_n = A_n + rot.rotate(q_flat_n, heel_local)
    q_hs = orient(yaw_n, p_hs_next)
    a_hs = heel_n - rot.rotate(q_hs, heel_local)
    v_hs = HEEL_CONTACT_SPEED * (a_hs - a_to) / stride_s  # ≈ 0.6·walking speed, along the step
    v_hs[:, 1] = 0.0
    a_sw = (
        a_to
        + min_jerk(x)[:, None] * (a_hs - a_to)
        + _h_start(x)[:, None] * v_to * swing_s
        + _h_end(x)[:, None] * v_hs * swing_s
    )
    a_sw[:, 1] += SWING_LIFT * subject.height_m * rho_now * np.sin(np.pi * x**0.8) ** 2
    y = np.clip(x / 0.92, 0.0, 1.0)  # foot pitch: keeps rotating heel-up briefly, then toes up before contact
    y2 = np.clip(x / 0.25, 0.0, 1.0)
    p_sw = p_to + min_jerk(y) * (p_hs_next - p_to) + _h_start(y2) * rate_to * 0.25 * swing_s
    yaw_sw = yaw_k + min_jerk(x) * (yaw_n - yaw_k)
    q_sw = orient(yaw_sw, p_sw)
    y = np.clip(x / 0.5, 0.0, 1.0)  # toes return to neutral by mid-swing
    toe_sw = -p_to * (1.0 - min_jerk(y)) - _h_start(y) * rate_to * 0.5 * swing_s
    ankle = np.where(sw[:, None], a_sw, ankle)
    q_foot = np.where(sw[:, None], q_sw, q_foot)
    toe = np.where(sw, toe_sw, toe)
    return ankle, q_foot, toe, phase, np.where(sw, x, -1.0), rho_now * gait_amp


def _h_start(x: np.ndarray) -> np.ndarray:
    """Quintic Hermite basis with unit slope at x = 0 and zero value, slope, curvature elsewhere at the ends."""
    x = np.clip(x, 0.0, 1.0)
    return x - 6 * x**3 + 8 * x**4 - 3 * x**5


def _h_end(x: np.ndarray) -> np.ndarray:
    """Quintic Hermite basis with unit slope at x = 1 and zero value, slope, curvature elsewhere at the ends."""
    x = np.clip(x, 0.0, 1.0)
    return x**3 * (-4.0 + 7.0 * x - 3.0 * x**2)


def _lowpass(x: np.ndarray, rate_hz: float, cutoff_hz: float) -> np.ndarray:
    if len(x) <= 12 or cutoff_hz >= 0.45 * rate_hz:
        return x
    b, a = butter(2, cutoff_hz / (0.5 * rate_hz))
    return filtfilt(b, a, x, axis=0, padtype="constant")


def _pelvis_height(
    bound: np.ndarray,
    phase_l: np.ndarray,
    a: np.ndarray,
    subject: Subject,
    step_m: float,
    stride_s: float,
    rate_hz: float,
) -> np.ndarray:
    """Pelvis height [T] m: a smooth step-frequency bob, highest at mid-stance, staying below the reach bound.

    h = h0(t) − A·a(t)·c(φ) with c = (1 − cos 4π(φ − 0.23))/2 (0 at mid-stance of either leg, 1 at
    double support). The bob
    amplitude A is the one (from 0.2–1.6× a nominal 2.5 % of stature per 0.4·stature step) that keeps the
    pelvis highest on average in steady walking (straightest knees); h0 is the lowest value of
    bound + A·a·c over a step, smoothed at 1 Hz, less the mid-stance knee-flexion dip.
    """
    c = 0.5 * (1.0 - np.cos(4 * np.pi * (phase_l - 0.23)))
    win = max(3, int(round(0.5 * stride_s * rate_hz)) | 1)
    finite = np.where(np.isfinite(bound), bound, np.nanmax(np.where(np.isfinite(bound), bound, np.nan)))
    nominal = 0.025 * subject.height_m * step_m / (0.4 * subject.height_m)
    steady = a > 0.99
    best, best_mean = None, -np.inf
    for A in nominal * np.linspace(0.2, 1.6, 15):
        h0 = minimum_filter1d(finite + A * a * c, win, mode="nearest")
        h = _lowpass(h0, rate_hz, 1.0) - A * a * c
        m = h[steady].mean() if steady.any() else h.mean()
        if m > best_mean:
            best, best_mean = h, m
    dip = MIDSTANCE_DIP * subject.height_m * a * (1.0 - c)
    h = best - dip
    # Where the 1 Hz smoothing rose above the bound (ramps), pull down smoothly.
    excess = np.maximum(h - finite, 0.0)
    return h - _lowpass(maximum_filter1d(excess, win, mode="nearest"), rate_hz, 2.0) * 1.2


def walk(
    subject: Subject,
    seconds: float,
    rate_hz: float,
    rng: np.random.Generator,
    *,
    speed_m_s: float | None = None,
    cadence_spm: float | None = None,
    turn_deg_s: float = 0.0,
    arm_swing: float = 1.0,
    ramp_s: float = 1.5,
) -> Motion:
    """Level walking that starts and ends standing still, facing +z (SMPL forward) at the origin.

    speed_m_s: steady speed (default 1.3 m/s × the subject's tempo, clipped to 0.8–1.5); cadence_spm:
    steps per minute (default :func:`default_cadence`); turn_deg_s: heading change rate while walking
    (+ turns left); arm_swing: arm swing factor; ramp_s: gait initiation / termination time (s).
    meta holds speed, cadence, duty factor and each foot's gait phase (for tests and plots).
    """
    if speed_m_s is None:
        speed_m_s = float(np.clip(1.3 * subject.tempo, 0.8, 1.5))
    if not 0.3 <= speed_m_s <= MAX_SPEED_M_S:
        raise ValueError(
            f"walk: speed_m_s {speed_m_s} is outside 0.3–{MAX_SPEED_M_S} m/s (faster walking would need hip "
            "extension beyond the modelled range; running is not modelled)"
        )
    if cadence_spm is None:
        cadence_spm = default_cadence(speed_m_s, subject.height_m)
    step_m = speed_m_s * 60.0 / cadence_spm
    lo, hi = 0.15 * subject.height_m, 0.5 * subject.height_m
    if not 50.0 <= cadence_spm <= 160.0 or not lo <= step_m <= hi:
        c_lo, c_hi = max(50.0, 60.0 * speed_m_s / hi), min(160.0, 60.0 * speed_m_s / lo)
        raise ValueError(
            f"walk: {speed_m_s:.2f} m/s at {cadence_spm:.0f} steps/min means {step_m:.2f} m steps for a "
            f"{subject.height_m:.2f} m body (plausible: {lo:.2f}–{hi:.2f} m, cadence 50–160); "
            f"choose a cadence between {c_lo:.0f} and {c_hi:.0f} steps/min"
        )
    n = n_frames(seconds, rate_hz)
    t = np.arange(n) / rate_hz
    dt = 1.0 / rate_hz
    stride_s = 120.0 / cadence_spm
    beta = duty_factor(speed_m_s)
    # Gait envelope: quiet standing for half a stride, walking ramps up, and stops one stride before the
    # end, so the last steps land and the body stands still in the neutral stance at both ends.
    settle = min(stride_s, 0.2 * t[-1])
    start = min(0.5 * stride_s, 0.1 * t[-1])
    active = t[-1] - settle - start
    # Short walks: keep ramps at least MIN_RAMP_S and lower the peak instead (a few small steps).
    ramp_s = max(min(ramp_s, 0.4 * active), min(MIN_RAMP_S, 0.5 * active))
    peak = min(1.0, active / (2.0 * MIN_RAMP_S))
    a = peak * envelope(t - start, active, ramp_s) * (t >= start)
    # Gait phase of the left leg (cycles); the speed fluctuates at twice the stride frequency.
    noise = smooth_noise(n, rate_hz, 0.5, rng, dims=2, low_fraction=0.2)
    phase_rate = (1.0 + 0.01 * noise[:, 0]) / stride_s
    phase_l = np.concatenate([[0.0], np.cumsum(0.5 * (phase_rate[1:] + phase_rate[:-1]) * dt)])
    # Time warp: the footholds are indexed in "gait time" τ = phase·T, so variability shifts steps too.
    tau = phase_l * stride_s
    v = speed_m_s * a * (1.0 + 0.04 * np.cos(4 * np.pi * (phase_l - 0.05)))
    heading = np.concatenate([[0.0], np.cumsum(0.5 * (a[1:] + a[:-1]) * dt)]) * turn_deg_s * _DEG
    fwd = np.stack([np.sin(heading), np.cos(heading)], -1)  # SMPL forward (+z) turned by heading about y
    dist = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)])
    path = np.concatenate([[[0.0, 0.0]], np.cumsum(0.5 * (fwd[1:] + fwd[:-1]) * np.diff(dist)[:, None], 0)])
    neutral = neutral_stance(subject)
    # Upper body and pelvis channels (deviations from neutral).
    d = _DEG
    amp = a * (step_m / (0.4 * subject.height_m))  # excursions grow with step length
    ch: dict[str, np.ndarray] = {"heading": heading}
    # Pelvic rotation and anterior tilt grow with step length (they lend the hips reach on long steps).
    long = max(step_m / subject.height_m - 0.36, 0.0)
    ch["pelvis_rotation"] = -(4.0 + 40.0 * long) * d * amp * np.cos(2 * np.pi * phase_l)
    ch["pelvis_obliquity"] = 4.0 * d * amp * np.cos(2 * np.pi * (phase_l - 0.2))
    ch["pelvis_tilt"] = d * a * (1.0 + 60.0 * long + 1.5 * np.cos(4 * np.pi * (phase_l - 0.1)))
    ch["trunk_rotation"] = -1.5 * ch["pelvis_rotation"]
    ch["trunk_flexion"] = 2.0 * d * amp
    ch["head_rotation"] = -(ch["pelvis_rotation"] + ch["trunk_rotation"])
    ch["head_flexion"] = -ch["trunk_flexion"] - ch["pelvis_tilt"]
    for side, ph in (("left", phase_l), ("right", phase_l + 0.5)):
        back = np.cos(2 * np.pi * (ph - 0.5))  # +1 when this leg is back: the same-side arm is forward
        swing = arm_swing * amp * (1.0 + 0.03 * noise[:, 1])
        ch[f"{side}_shoulder_flexion"] = swing * (2.0 + 12.0 * back) * d
        ch[f"{side}_elbow_flexion"] = swing * (3.0 + 10.0 * (1 + back) / 2) * d
    q_upper = C.pose_from_channels(merged(subject, ch), n)
    # Two passes: where the first leaves the stance ankle dorsiflexed beyond MAX_STANCE_DORSIFLEXION (the
    # pelvis ran ahead of a flat foot), the heel rises earlier by that much in the second.
    boost = {"left": np.zeros(n), "right": np.zeros(n)}
    for attempt in range(2):
        feet, toes, phases, swing_x, excursion = {}, {}, {}, {}, {}
        for side, t0 in (("left", 0.0), ("right", -0.5 * stride_s)):
            ankle, q_foot, toe, ph, x, exc = _foot_track(
                side, tau, t0, stride_s, beta, path, heading, neutral, subject, step_m, a, boost[side]
            )
            feet[side], toes[side], phases[side], swing_x[side], excursion[side] = (ankle, q_foot), toe, ph, x, exc
        q = q_upper.copy()
        # Pelvis: path + sway, height from leg reach.
        root = np.zeros((n, 3))
        side_dir = np.stack([np.cos(heading), -np.sin(heading)], -1)  # body-left (+x) turned by heading
        sway = 0.025 * amp * np.cos(2 * np.pi * (phase_l - 0.3))
        root[:, 0] = path[:, 0] + sway * side_dir[:, 0]
        root[:, 2] = path[:, 1] + sway * side_dir[:, 1]
        bound = np.full(n, np.inf)
        off = subject.offsets
        l1, l2 = np.linalg.norm(off[JOINT_INDEX["left_knee"]]), np.linalg.norm(off[JOINT_INDEX["left_ankle"]])
        k_min = subject.knee_rest_deg * d
        L = np.sqrt(l1**2 + l2**2 + 2 * l1 * l2 * np.cos(k_min))
        for side in ("left", "right"):
            hip_rel = rot.rotate(q[:, 0], off[JOINT_INDEX[f"{side}_hip"]])
            ankle = feet[side][0]
            dxz2 = (ankle[:, 0] - root[:, 0] - hip_rel[:, 0]) ** 2 + (ankle[:, 2] - root[:, 2] - hip_rel[:, 2]) ** 2
            reach = ankle[:, 1] - hip_rel[:, 1] + np.sqrt(np.maximum(L**2 - dxz2, 0.0))
            bears = (swing_x[side] < 0) | (swing_x[side] > TERMINAL_SWING)
            bound = np.minimum(bound, np.where(bears, reach, np.inf))
        bound = np.minimum(bound, neutral["root_pos"][1])
        h = _pelvis_height(bound, phase_l, a, subject, step_m, stride_s, rate_hz)
        # Standing still at both ends: exactly the neutral stance height (the smoothing window reaches in).
        root[:, 1] = h + (1.0 - a) ** 8 * (neutral["root_pos"][1] - h)
        # Swing feet: a target beyond comfortable reach (knee < SWING_SOFT_KNEE) is pulled softly toward the
        # hip; the softening fades out at toe-off and heel strike, where the target is a stance target.
        L_soft = np.sqrt(l1**2 + l2**2 + 2 * l1 * l2 * np.cos(SWING_SOFT_KNEE))
        for side in ("left", "right"):
            x = swing_x[side]
            edge = np.clip(np.minimum(x / 0.2, (TERMINAL_SWING - x) / 0.1), 0.0, 1.0)
            L_s = L - 1e-3 - min_jerk(edge) * (L - 1e-3 - L_soft)
            hip_w = root + rot.rotate(q[:, 0], off[JOINT_INDEX[f"{side}_hip"]])
            vec = feet[side][0] - hip_w
            dist = np.linalg.norm(vec, axis=-1)
            span = np.maximum(L - L_s, 1e-6)
            soft = np.where(dist > L_s, L_s + span * np.tanh((dist - L_s) / span), dist)
            pull = np.clip(excursion[side], 0.0, 1.0) ** 2  # no pulling while standing still
            scale = np.where(x >= 0, 1.0 + pull * (soft / np.maximum(dist, 1e-9) - 1.0), 1.0)
            feet[side] = (hip_w + vec * scale[:, None], feet[side][1])
        # Where a target is still beyond the straight leg (ramps, smoothing), lower the pelvis smoothly there.
        root[:, 1] -= reach_correction(q[:, 0], root, feet, off, rate_hz, window_s=0.25 * stride_s)
        q = solve_legs("walk", q, root, feet, off, tol_m=0.002)
        # Mid-swing the ankle is near neutral relative to the shank (the foot hangs with it), rather than
        # following the world-pitch schedule that toe-off and heel strike need.
        for side in ("left", "right"):
            x = swing_x[side]
            w = (
                np.where(x >= 0, np.sin(np.pi * np.clip(x, 0.0, 1.0)) ** 2, 0.0)
                * np.clip(4.0 * excursion[side], 0.0, 1.0)  # (none while standing still)
            )
            target = _rot_x(np.full(n, -SWING_DORSIFLEXION))
            j = JOINT_INDEX[f"{side}_ankle"]
            q[:, j] = rot.slerp(q[:, j], target, w)
        if attempt == 0:
            ang = C.anatomical_angles(q)
            for side in ("left", "right"):
                over = ang[f"{side}_ankle_dorsiflexion"] - MAX_STANCE_DORSIFLEXION
                k = 2.0 * _DEG
                soft = k * np.logaddexp(0.0, over / k)  # smooth max(over, 0)
                boost[side] = 1.1 * _lowpass(np.where(swing_x[side] < 0, soft, 0.0), rate_hz, 4.0)
    for side in ("left", "right"):
        q[:, JOINT_INDEX[f"{side}_foot"]] = _rot_x(toes[side])
    return Motion(
        name="walk",
        rate_hz=rate_hz,
        joint_rotvec=rot.as_rotvec(q),
        root_pos=root,
        offsets=off,
        meta={
            "height_m": subject.height_m,
            "speed_m_s": speed_m_s,
            "cadence_spm": cadence_spm,
            "duty_factor": beta,
            "step_m": step_m,
            "turn_deg_s": turn_deg_s,
            "ramp_s": ramp_s,
            "phase_left": phases["left"],
            "phase_right": phases["right"],
        },
    )
