"""Standing with the feet planted: the neutral stance, the I-pose, relaxed standing, and the engine for
every exercise in which the pelvis moves over fixed feet (squats, bends, sit-to-stand, lunges).

:func:`planted_motion` takes anatomical channels for the upper body and the pelvis orientation, a
pelvis displacement from the neutral stance, and (optionally) where each foot must be; it solves
the legs by inverse kinematics (leg_ik.py), so the feet do not slide whatever the pelvis does.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy.ndimage import maximum_filter1d
from scipy.signal import butter, filtfilt

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_INDEX
from imocap.core.body.kinematics import forward_kinematics
from imocap.core.body.motion import Motion
from imocap.core.motion import channels as C
from imocap.core.motion.ground import ground_root
from imocap.core.motion.leg_ik import MIN_KNEE_FLEXION, solve_leg
from imocap.core.motion.profiles import smooth_noise
from imocap.core.motion.subject import Subject

_DEG = np.pi / 180.0


def n_frames(seconds: float, rate_hz: float) -> int:
    """Number of frames for ``seconds`` at ``rate_hz`` (at least 2); ValueError for non-positive input."""
    if not seconds > 0 or not rate_hz > 0:
        raise ValueError(f"seconds ({seconds}) and rate_hz ({rate_hz}) must be positive")
    return max(2, int(round(seconds * rate_hz)))


def neutral_stance(subject: Subject) -> dict[str, np.ndarray]:
    """The neutral standing pose, placed on the floor facing +z at the origin.

    Returns dict with 'root_pos' [3] m, 'q_world' [24, 4] and 'pos' [24, 3] m (FK), 'joint_q' [24, 4].
    """
    q = C.pose_from_channels(C.neutral_channels(subject), 1)
    root = ground_root(q, subject.offsets, subject.pelvis_height_m, travel=False)
    qw, pos = forward_kinematics(q, subject.offsets, root)
    return {"root_pos": root[0], "q_world": qw[0], "pos": pos[0], "joint_q": q[0]}


def merged(subject: Subject, channels: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Neutral channels of ``subject`` with ``channels`` added on top (deviations from neutral, rad)."""
    out: dict[str, np.ndarray] = dict(C.neutral_channels(subject))
    for k, v in channels.items():
        out[k] = out.get(k, 0.0) + np.asarray(v, dtype=float)
    return out


def planted_motion(
    name: str,
    subject: Subject,
    rate_hz: float,
    channels: Mapping[str, np.ndarray],
    n: int,
    pelvis_shift: np.ndarray | None = None,
    feet: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
    meta: dict | None = None,
    free: tuple[str, ...] = (),
    toes: Mapping[str, np.ndarray] | None = None,
) -> Motion:
    """A motion whose legs are solved so the feet stay where they must.

    channels: deviations from the neutral pose (rad, [T] each; leg channels are ignored — the IK sets
    hips, knees, ankles); n: frames; pelvis_shift: [T, 3] m root displacement from the neutral stance
    (SMPL world; zero when None); feet: optional per side ('left'/'right') (ankle_world [T, 3] m,
    q_world_foot [T, 4]) — by default each foot stays flat where it is in the neutral stance; free:
    sides ('left'/'right') whose leg follows its channels instead (a leg swinging in the air); toes:
    optional per side toe-joint pitch [T] rad about x (negative lifts the toes; keeps them flat when
    the heel rises).
    Where a target would be out of the leg's reach the pelvis is lowered smoothly (reach_correction);
    ValueError if a target still cannot be reached within 1 cm.
    """
    neutral = neutral_stance(subject)
    q = C.pose_from_channels(merged(subject, channels), n)
    root = np.broadcast_to(neutral["root_pos"], (n, 3)).copy()
    if pelvis_shift is not None:
        root += np.asarray(pelvis_shift, dtype=float)
    targets = {}
    for side, _ in C.SIDES:
        if side in free:
            continue
        a = JOINT_INDEX[f"{side}_ankle"]
        default = (np.broadcast_to(neutral["pos"][a], (n, 3)), np.broadcast_to(neutral["q_world"][a], (n, 4)))
        targets[side] = (feet or {}).get(side, default)
    root[:, 1] -= reach_correction(q[:, 0], root, targets, subject.offsets, rate_hz)
    q = solve_legs(name, q, root, targets, subject.offsets)
    for side, pitch in (toes or {}).items():
        p = np.asarray(pitch, dtype=float)
        q[:, JOINT_INDEX[f"{side}_foot"]] = rot.from_rotvec(np.stack([p, 0 * p, 0 * p], -1))
    return Motion(
        name=name,
        rate_hz=rate_hz,
        joint_rotvec=rot.as_rotvec(q),
        root_pos=root,
        offsets=subject.offsets,
        meta={"height_m": subject.height_m, **(meta or {})},
    )


def reach_correction(
    q_root: np.ndarray,
    root_pos: np.ndarray,
    feet: Mapping[str, tuple[np.ndarray, np.ndarray]],
    offsets: np.ndarray,
    rate_hz: float,
    window_s: float = 0.3,
) -> np.ndarray:
    """[T] m to lower the pelvis by so every ankle target is within reach (smooth, zero where reachable).

    Where a target is further from its hip than the straight leg (knee 0.5°), the shortfall is spread
    over ±``window_s``/2 (running maximum) and low-pass filtered at 3 Hz, then re-checked (4 passes).
    Generators ask for reachable poses; this guards short or fast variants against a locked knee.
    """
    off = np.asarray(offsets, dtype=float)
    root = np.array(root_pos, dtype=float)
    n = len(root)
    lower = np.zeros(n)
    win = max(3, int(round(window_s * rate_hz)) | 1)
    for _ in range(4):
        miss = np.zeros(n)
        for side, (ankle, _) in feet.items():
            l1 = np.linalg.norm(off[JOINT_INDEX[f"{side}_knee"]])
            l2 = np.linalg.norm(off[JOINT_INDEX[f"{side}_ankle"]])
            L_max = np.sqrt(l1**2 + l2**2 + 2 * l1 * l2 * np.cos(MIN_KNEE_FLEXION))
            hip = root + rot.rotate(q_root, off[JOINT_INDEX[f"{side}_hip"]])
            miss = np.maximum(miss, np.linalg.norm(np.asarray(ankle) - hip, axis=-1) - L_max)
        if miss.max() < 2e-4:
            break
        step = maximum_filter1d(np.maximum(miss, 0.0), win, mode="nearest")
        if n > 12 and rate_hz > 6.7:
            b, a = butter(2, 3.0 / (0.5 * rate_hz))
            step = filtfilt(b, a, step, padtype="constant")
        step = 1.5 * np.maximum(step, 0.0)
        lower += step
        root[:, 1] -= step
    return lower


def solve_legs(
    name: str,
    joint_q: np.ndarray,
    root_pos: np.ndarray,
    feet: Mapping[str, tuple[np.ndarray, np.ndarray]],
    offsets: np.ndarray,
    tol_m: float = 0.01,
) -> np.ndarray:
    """joint_q [T, 24, 4] with hips, knees and ankles replaced by the leg IK for the given foot targets.

    feet: side → (ankle_world [T, 3] m, q_world_foot [T, 4]); root_pos: [T, 3] m. The root rotation in
    joint_q is kept. ValueError when a target is out of reach by more than ``tol_m``.
    """
    q = np.array(joint_q, dtype=float)
    for side, (ankle_w, q_foot) in feet.items():
        qh, qk, qa, miss = solve_leg(q[:, 0], root_pos, ankle_w, q_foot, offsets, side)
        if miss.max() > tol_m:
            raise ValueError(
                f"motion '{name}': the {side} foot target is {1000 * miss.max():.0f} mm out of reach; "
                "lower the pelvis or bring the feet closer"
            )
        q[:, JOINT_INDEX[f"{side}_hip"]] = qh
        q[:, JOINT_INDEX[f"{side}_knee"]] = qk
        q[:, JOINT_INDEX[f"{side}_ankle"]] = qa
    return q


def i_pose(subject: Subject, seconds: float, rate_hz: float, rng: np.random.Generator, *, sway: float = 0.0) -> Motion:
    """Static I-pose (thesis §5.5): upright, arms by the sides, palms toward the thighs, head level.

    sway: postural sway amplitude (0 = perfectly still, the default; 1 = a typical relaxed stance,
    ~5 mm pelvis RMS). Used as the static calibration pose of chapter 5.
    """
    n = n_frames(seconds, rate_hz)
    if sway == 0.0:
        return planted_motion("i_pose", subject, rate_hz, {}, n, meta={"static": True})
    return _swaying("i_pose", subject, rate_hz, n, rng, sway, arms=0.0)


def rest(
    subject: Subject,
    seconds: float,
    rate_hz: float,
    rng: np.random.Generator,
    *,
    sway: float = 1.0,
    knee_give: float = 1.0,
) -> Motion:
    """Relaxed standing: postural sway of the pelvis over planted feet, slow drifts of arms, trunk and head.

    sway: amplitude factor (1 ≈ 5 mm RMS pelvis sway, ~1–2° joint drifts, below 0.5 Hz); knee_give:
    factor of the pelvis' up-down give (1: up to 2 mm). Near straight knees the leg IK turns 2 mm into
    knee swings of 2.5–12° at up to 16 °/s (p95, sway 1), more than quiet standing shows; 0 keeps the
    knees still but for the horizontal sway (the lower-body bench's quiet stance).
    """
    return _swaying("rest", subject, rate_hz, n_frames(seconds, rate_hz), rng, sway, arms=1.0, knee_give=knee_give)


def _swaying(
    name: str, subject: Subject, rate_hz: float, n: int, rng, sway: float, arms: float, knee_give: float = 1.0
) -> Motion:
    if sway < 0:
        raise ValueError(f"sway must be ≥ 0, got {sway}")
    noise = smooth_noise(n, rate_hz, 0.4, rng, dims=10)
    # Start and end exactly at the neutral stance so segments join (taper the first/last second).
    t = np.arange(n) / rate_hz
    taper = np.clip(np.minimum(t, t[-1] - t) / 1.0, 0.0, 1.0)
    taper = taper**2 * (3 - 2 * taper)
    k = sway * taper
    shift = np.zeros((n, 3))
    shift[:, 0] = 0.003 * k * noise[:, 0]
    shift[:, 2] = 0.005 * k * noise[:, 1]
    shift[:, 1] = -0.002 * knee_give * k * np.abs(noise[:, 2])  # tiny knee give, never higher than straight
    d = _DEG
    ch = {
        "trunk_flexion": 1.0 * d * k * noise[:, 3],
        "trunk_lateral": 0.7 * d * k * noise[:, 4],
        "head_rotation": 3.0 * d * k * noise[:, 5],
        "head_flexion": 2.0 * d * k * noise[:, 6],
        "left_shoulder_flexion": 2.0 * d * arms * k * noise[:, 7],
        "right_shoulder_flexion": 2.0 * d * arms * k * noise[:, 8],
        "left_elbow_flexion": 2.0 * d * arms * k * np.abs(noise[:, 9]),
        "right_elbow_flexion": 2.0 * d * arms * k * np.abs(noise[:, 9]),
    }
    return planted_motion(name, subject, rate_hz, ch, n, pelvis_shift=shift, meta={"sway": sway})
