"""Anatomical channels (named clinical angles) ↔ SMPL parent-relative joint rotations.

Procedural motions are written in clinical terms — hip flexion, knee flexion, shoulder abduction —
as arrays of angles over time (rad, [T]). This module turns them into SMPL joint rotations and back,
and holds the physiological ranges the generators keep to (tested in tests/core/motion).

SMPL frame: x to the body's left, y up, z forward; rest = T-pose (arms along ±x, legs along −y).
Signs, verified by forward kinematics in the tests (s = +1 for left, −1 for right; mirroring the
body across its sagittal plane keeps rotations about x and flips those about y and z, hence the s):

=====================  ================================  ==========================================
channel                joint rotation                    positive means
=====================  ================================  ==========================================
heading                root, about y (first)             the whole body turns to its left
pelvis_rotation        root, about y                     pelvis turns to the left
pelvis_tilt            root, about x                     anterior tilt (top of pelvis forward)
pelvis_obliquity       root, about z                     left side of the pelvis up
{s}_hip_flexion        hip, −x                           thigh forward
{s}_hip_abduction      hip, s·z                          thigh away from the midline
{s}_hip_rotation       hip, −s·y (last)                  internal rotation (toes inward)
{s}_knee_flexion       knee, +x                          shank backward
{s}_ankle_dorsiflexion ankle, −x                         toes up
{s}_ankle_inversion    ankle, −s·z                       sole turns inward
trunk_flexion          spine1–3, +x (0.40/0.35/0.25)     bend forward
trunk_lateral          spine1–3, −z                      bend to the left
trunk_rotation         spine1–3, +y (0.20/0.35/0.45)     thorax turns to the left
head_flexion           neck/head, +x (0.4/0.6)           nod forward
head_lateral           neck/head, −z                     tilt to the left
head_rotation          neck/head, +y                     look to the left
{s}_collar_elevation   collar, s·z                       shoulder girdle up (shrug)
{s}_collar_protraction collar, −s·y                      shoulder girdle forward
{s}_shoulder_flexion   shoulder, −x, on the arm hanging  arm forward (and up)
{s}_shoulder_abduction shoulder, s·z, on the arm hanging arm sideways away from the body
{s}_shoulder_rotation  shoulder, −s·y (last)             internal rotation of the humerus
{s}_elbow_flexion      elbow, −s·y                       forearm toward the upper arm
{s}_forearm_pronation  elbow, +x (last)                   palm turns backward from facing the thigh
{s}_wrist_flexion      wrist, −s·z                       hand toward the palm
=====================  ================================  ==========================================

Shoulder channels are measured from the arm hanging down by the side (the I-pose, thesis §5.5):
``q_shoulder = A ⊗ D`` with ``D`` = ∓90° about z (turns the T-pose arm down, palm toward the thigh)
and ``A`` = intrinsic X–Z–Y Euler of (−flexion, s·abduction, −s·rotation). Hips, knees, ankles,
spine, neck and head use intrinsic X–Z–Y (sagittal first, long axis last); collars Y–Z–X; elbows
Y–Z–X (flexion first, pronation about the forearm last); wrists Z–Y–X.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_INDEX, N_JOINTS

SIDES = (("left", 1.0), ("right", -1.0))

SPINE = ("spine1", "spine2", "spine3")
#: Share of trunk flexion / lateral bend / rotation carried by spine1, spine2, spine3.
SPINE_FLEX_WEIGHTS = (0.40, 0.35, 0.25)
SPINE_LATERAL_WEIGHTS = (0.35, 0.35, 0.30)
SPINE_ROTATION_WEIGHTS = (0.20, 0.35, 0.45)
#: Share of head flexion / lateral / rotation carried by neck and head.
HEAD_WEIGHTS = (0.4, 0.6)

_DEG = np.pi / 180.0

#: Physiological ranges kept by the generators, degrees (min, max), after Kapandji / AAOS normal
#: ranges of motion, narrowed where daily movements stay inside (e.g. knee 0–140°, elbow 0–145°).
#: Shoulder ranges are checked as elevation (0–180°), extension behind the body (≤ 60°) and axial
#: rotation (±90°), since flexion/abduction Euler angles are ill-conditioned near 90° abduction.
RANGES_DEG: dict[str, tuple[float, float]] = {
    "pelvis_tilt": (-30.0, 75.0),
    "pelvis_obliquity": (-20.0, 20.0),
    "hip_flexion": (-30.0, 130.0),
    "hip_abduction": (-30.0, 50.0),
    "hip_rotation": (-45.0, 45.0),
    "knee_flexion": (0.0, 140.0),
    "ankle_dorsiflexion": (-50.0, 35.0),
    "ankle_inversion": (-20.0, 30.0),
    "trunk_flexion": (-30.0, 80.0),
    "trunk_lateral": (-35.0, 35.0),
    "trunk_rotation": (-45.0, 45.0),
    "head_flexion": (-60.0, 70.0),
    "head_lateral": (-45.0, 45.0),
    "head_rotation": (-80.0, 80.0),
    "collar_elevation": (-10.0, 40.0),
    "collar_protraction": (-20.0, 30.0),
    "shoulder_elevation": (0.0, 180.0),
    "shoulder_extension": (-180.0, 60.0),
    "shoulder_axial": (-90.0, 90.0),
    "elbow_flexion": (0.0, 145.0),
    "forearm_pronation": (-85.0, 85.0),
    "wrist_flexion": (-70.0, 80.0),
}

ROOT_CHANNELS = ("heading", "pelvis_rotation", "pelvis_tilt", "pelvis_obliquity")
SIDED_CHANNELS = (
    "hip_flexion",
    "hip_abduction",
    "hip_rotation",
    "knee_flexion",
    "ankle_dorsiflexion",
    "ankle_inversion",
    "collar_elevation",
    "collar_protraction",
    "shoulder_flexion",
    "shoulder_abduction",
    "shoulder_rotation",
    "elbow_flexion",
    "forearm_pronation",
    "wrist_flexion",
)
MIDLINE_CHANNELS = (
    "trunk_flexion",
    "trunk_lateral",
    "trunk_rotation",
    "head_flexion",
    "head_lateral",
    "head_rotation",
)
#: Every channel :func:`pose_from_channels` reads.
CHANNEL_NAMES: tuple[str, ...] = (
    ROOT_CHANNELS + MIDLINE_CHANNELS + tuple(f"{s}_{c}" for s, _ in SIDES for c in SIDED_CHANNELS)
)


def arm_down(sign: float) -> np.ndarray:
    """[4] q turning the T-pose arm of side ``sign`` (+1 left, −1 right) to hang down, palm toward the thigh."""
    return rot.from_rotvec([0.0, 0.0, -sign * np.pi / 2])


def _get(ch: Mapping[str, np.ndarray], name: str, T: int) -> np.ndarray:
    v = ch.get(name)
    if v is None:
        return np.zeros(T)
    v = np.broadcast_to(np.asarray(v, dtype=float), (T,))
    if not np.all(np.isfinite(v)):
        raise ValueError(f"channel '{name}' has NaN or infinite values")
    return v


def pose_from_channels(channels: Mapping[str, np.ndarray], n_frames: int) -> np.ndarray:
    """Joint rotations q_parent_from_joint [T, 24, 4] from anatomical channels (rad, each [T] or scalar).

    Missing channels are 0 (the T-pose for the arms: give shoulder channels via :func:`neutral_channels`
    to hang them). Unknown names raise ValueError listing the known ones.
    """
    unknown = sorted(set(channels) - set(CHANNEL_NAMES))
    if unknown:
        raise ValueError(f"unknown channels {unknown}; known channels: {', '.join(CHANNEL_NAMES)}")
    T = int(n_frames)
    g = lambda n: _get(channels, n, T)  # noqa: E731
    q = rot.identity((T, N_JOINTS))
    zero = np.zeros(T)
    yaw = g("heading") + g("pelvis_rotation")
    q[:, 0] = rot.from_euler(np.stack([yaw, g("pelvis_tilt"), g("pelvis_obliquity")], -1), "YXZ")
    for w_f, w_l, w_r, name in zip(
        SPINE_FLEX_WEIGHTS, SPINE_LATERAL_WEIGHTS, SPINE_ROTATION_WEIGHTS, SPINE, strict=True
    ):
        e = np.stack([w_f * g("trunk_flexion"), -w_l * g("trunk_lateral"), w_r * g("trunk_rotation")], -1)
        q[:, JOINT_INDEX[name]] = rot.from_euler(e, "XZY")
    for w, name in zip(HEAD_WEIGHTS, ("neck", "head"), strict=True):
        e = np.stack([g("head_flexion"), -g("head_lateral"), g("head_rotation")], -1) * w
        q[:, JOINT_INDEX[name]] = rot.from_euler(e, "XZY")
    for side, s in SIDES:
        c = lambda n: g(f"{side}_{n}")  # noqa: E731, B023
        j = lambda n: JOINT_INDEX[f"{side}_{n}"]  # noqa: E731, B023
        q[:, j("hip")] = rot.from_euler(
            np.stack([-c("hip_flexion"), s * c("hip_abduction"), -s * c("hip_rotation")], -1), "XZY"
        )
        q[:, j("knee")] = rot.from_euler(np.stack([c("knee_flexion"), zero, zero], -1), "XZY")
        q[:, j("ankle")] = rot.from_euler(
            np.stack([-c("ankle_dorsiflexion"), -s * c("ankle_inversion"), zero], -1), "XZY"
        )
        q[:, j("collar")] = rot.from_euler(
            np.stack([-s * c("collar_protraction"), s * c("collar_elevation"), zero], -1), "YZX"
        )
        A = rot.from_euler(
            np.stack([-c("shoulder_flexion"), s * c("shoulder_abduction"), -s * c("shoulder_rotation")], -1), "XZY"
        )
        q[:, j("shoulder")] = rot.mul(A, arm_down(s))
        q[:, j("elbow")] = rot.from_euler(np.stack([-s * c("elbow_flexion"), zero, c("forearm_pronation")], -1), "YZX")
        q[:, j("wrist")] = rot.from_euler(np.stack([-s * c("wrist_flexion"), zero, zero], -1), "ZYX")
    return q


def rotvec_from_channels(channels: Mapping[str, np.ndarray], n_frames: int) -> np.ndarray:
    """Joint exponential maps [T, 24, 3] rad of :func:`pose_from_channels` (the ``Motion.joint_rotvec`` layout)."""
    return rot.as_rotvec(pose_from_channels(channels, n_frames))


def anatomical_angles(joint_q: np.ndarray) -> dict[str, np.ndarray]:
    """Clinical angles (rad, each [T]) read back from joint rotations q_parent_from_joint [T, 24, 4].

    The inverse of :func:`pose_from_channels` joint by joint (trunk and head angles are summed over
    their joints, exact for movements in one plane). Shoulders are reported as ``{s}_shoulder_elevation``
    (angle of the arm from hanging down, 0–π), ``{s}_shoulder_extension`` (angle of the arm behind the
    frontal plane of the thorax) and ``{s}_shoulder_axial`` (ISB Y–X–Y axial rotation of the humerus
    relative to hanging, first + third angle). Keys carry the side prefix as the channels do; compare
    with :data:`RANGES_DEG` (keys without the side).
    """
    q = np.asarray(joint_q, dtype=float)
    out: dict[str, np.ndarray] = {}
    e0 = rot.as_euler(q[:, 0], "YXZ")
    out["pelvis_tilt"], out["pelvis_obliquity"] = e0[:, 1], e0[:, 2]
    trunk = sum(rot.as_euler(q[:, JOINT_INDEX[n]], "XZY") for n in SPINE)
    out["trunk_flexion"], out["trunk_lateral"], out["trunk_rotation"] = trunk[:, 0], -trunk[:, 1], trunk[:, 2]
    head = sum(rot.as_euler(q[:, JOINT_INDEX[n]], "XZY") for n in ("neck", "head"))
    out["head_flexion"], out["head_lateral"], out["head_rotation"] = head[:, 0], -head[:, 1], head[:, 2]
    for side, s in SIDES:
        j = lambda n: JOINT_INDEX[f"{side}_{n}"]  # noqa: E731, B023
        e = rot.as_euler(q[:, j("hip")], "XZY")
        out[f"{side}_hip_flexion"], out[f"{side}_hip_abduction"], out[f"{side}_hip_rotation"] = (
            -e[:, 0],
            s * e[:, 1],
            -s * e[:, 2],
        )
        out[f"{side}_knee_flexion"] = rot.as_euler(q[:, j("knee")], "XZY")[:, 0]
        e = rot.as_euler(q[:, j("ankle")], "XZY")
        out[f"{side}_ankle_dorsiflexion"], out[f"{side}_ankle_inversion"] = -e[:, 0], -s * e[:, 1]
        e = rot.as_euler(q[:, j("collar")], "YZX")
        out[f"{side}_collar_protraction"], out[f"{side}_collar_elevation"] = -s * e[:, 0], s * e[:, 1]
        A = rot.mul(q[:, j("shoulder")], rot.conj(arm_down(s)))
        d = rot.rotate(A, [0.0, -1.0, 0.0])
        out[f"{side}_shoulder_elevation"] = np.arccos(np.clip(-d[:, 1], -1.0, 1.0))
        out[f"{side}_shoulder_extension"] = np.arcsin(np.clip(-d[:, 2], -1.0, 1.0))
        yxy = rot.as_euler(A, "YXY")
        out[f"{side}_shoulder_axial"] = np.angle(np.exp(1j * (yxy[:, 0] + yxy[:, 2])))
        e = rot.as_euler(q[:, j("elbow")], "YZX")
        out[f"{side}_elbow_flexion"], out[f"{side}_forearm_pronation"] = -s * e[:, 0], e[:, 2]
        out[f"{side}_wrist_flexion"] = -s * rot.as_euler(q[:, j("wrist")], "ZYX")[:, 0]
    return out


def range_violations(joint_q: np.ndarray, tol_deg: float = 0.5) -> dict[str, tuple[float, float]]:
    """Channels whose values leave :data:`RANGES_DEG` by more than ``tol_deg``: name → (min, max) seen, deg.

    joint_q: [T, 24, 4] q_parent_from_joint. An empty dict means every joint stayed in range.
    """
    bad: dict[str, tuple[float, float]] = {}
    for name, v in anatomical_angles(joint_q).items():
        key = name.split("_", 1)[1] if name.startswith(("left_", "right_")) else name
        lo, hi = RANGES_DEG[key]
        vd = np.rad2deg(v)
        if vd.min() < lo - tol_deg or vd.max() > hi + tol_deg:
            bad[name] = (float(vd.min()), float(vd.max()))
    return bad


def neutral_channels(subject) -> dict[str, float]:
    """Relaxed standing (the I-pose of thesis §5.5: arms by the sides, palms toward the thighs), rad.

    ``subject`` is a :class:`imocap.core.motion.subject.Subject`. Knees and hips are flexed by the same
    small angle so the shank is vertical and the foot flat; the head compensates the habitual trunk lean
    so the gaze is level.
    """
    d = _DEG
    ch = {
        "trunk_flexion": subject.trunk_lean_deg * d,
        "head_flexion": -subject.trunk_lean_deg * d,
    }
    for side, _ in SIDES:
        ch[f"{side}_hip_flexion"] = subject.knee_rest_deg * d
        ch[f"{side}_knee_flexion"] = subject.knee_rest_deg * d
        ch[f"{side}_shoulder_abduction"] = subject.arm_hang_deg * d
        ch[f"{side}_elbow_flexion"] = subject.elbow_rest_deg * d
    return ch
