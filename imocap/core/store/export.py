"""Exports of recorded poses and joint angles: CSV with σ, BVH animation of the body model, OpenSim .mot.

Inputs are arrays (the store's CLI decodes the recording): ``t_ns`` [T] int64 ns hub time,
``joint_rotvec`` [T, 24, 3] rad (parent-relative exp-maps, SMPL order, SMPL frame), ``sigma_aleatoric``
and ``sigma_epistemic`` [T, 24, 3] rad (1-σ per exp-map component; NaN where absent).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from imocap.core.body.joints import JOINT_INDEX, JOINT_NAMES
from imocap.core.body.motion import R_ENU_FROM_SMPL, Motion
from imocap.core.body.skeleton import pelvis_height, rest_offsets
from imocap.core.mocap.bvh import motion_to_bvh, write_bvh


class ExportError(ValueError):
    """A recording cannot be exported as asked; the message says why and what to do."""


def total_sigma(sigma_aleatoric: np.ndarray | None, sigma_epistemic: np.ndarray | None, shape) -> np.ndarray:
    """√(σ_a² + σ_e²) (law of total variance), NaN where neither is known. Shapes as ``shape``."""
    a = np.full(shape, np.nan) if sigma_aleatoric is None else np.asarray(sigma_aleatoric, float)
    e = np.full(shape, np.nan) if sigma_epistemic is None else np.asarray(sigma_epistemic, float)
    both = np.sqrt(np.nan_to_num(a) ** 2 + np.nan_to_num(e) ** 2)
    return np.where(np.isnan(a) & np.isnan(e), np.nan, both)


def write_pose_csv(
    path: str | Path,
    t_ns: np.ndarray,
    joint_rotvec: np.ndarray,
    sigma_aleatoric: np.ndarray | None = None,
    sigma_epistemic: np.ndarray | None = None,
    *,
    flags: np.ndarray | None = None,
    modes: list[str] | None = None,
) -> int:
    """One row per frame: ``t_s`` (hub time, s), ``flags``, ``mode``, then per SMPL joint and exp-map
    component c ∈ {x, y, z}: ``<joint>_r<c>_rad`` and its total σ ``<joint>_r<c>_sigma_rad``, plus the two
    parts ``..._sigma_aleatoric_rad`` / ``..._sigma_epistemic_rad``. Returns the number of rows."""
    T = len(t_ns)
    rv = np.asarray(joint_rotvec, float).reshape(T, len(JOINT_NAMES), 3)
    shape = rv.shape
    sa = np.full(shape, np.nan) if sigma_aleatoric is None else np.asarray(sigma_aleatoric, float).reshape(shape)
    se = np.full(shape, np.nan) if sigma_epistemic is None else np.asarray(sigma_epistemic, float).reshape(shape)
    st = total_sigma(sa, se, shape)
    header = ["t_s", "flags", "mode"]
    for j in JOINT_NAMES:
        for c in "xyz":
            header += [f"{j}_r{c}_rad", f"{j}_r{c}_sigma_rad", f"{j}_r{c}_sigma_aleatoric_rad"]
            header += [f"{j}_r{c}_sigma_epistemic_rad"]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for i in range(T):
            row: list = [f"{t_ns[i] / 1e9:.6f}", int(flags[i]) if flags is not None else 0, modes[i] if modes else ""]
            for j in range(len(JOINT_NAMES)):
                for c in range(3):
                    row += [_g(rv[i, j, c]), _g(st[i, j, c]), _g(sa[i, j, c]), _g(se[i, j, c])]
            w.writerow(row)
    return T


def write_joints_csv(
    path: str | Path,
    t_ns: np.ndarray,
    joints: list[str],
    sequences: list[str],
    angles: np.ndarray,
    sigma: np.ndarray | None = None,
    convention: str = "ISB",
) -> int:
    """Joint angles (JointAngles): ``t_s``, then per joint and angle k of its Euler sequence (e.g. ZXY):
    ``<joint>_<k><axis>_rad`` and ``<joint>_<k><axis>_sigma_rad`` (k = 1, 2, 3). Returns the rows."""
    T, J = len(t_ns), len(joints)
    a = np.asarray(angles, float).reshape(T, J, 3)
    s = np.full_like(a, np.nan) if sigma is None else np.asarray(sigma, float).reshape(T, J, 3)
    header = ["t_s"]
    for name, seq in zip(joints, sequences, strict=True):
        for k, axis in enumerate(seq.lower()[:3], 1):
            header += [f"{name}_{k}{axis}_rad", f"{name}_{k}{axis}_sigma_rad"]
    with open(path, "w", newline="") as f:
        f.write(f"# joint angles, {convention} convention; Euler sequence per joint in the column names\n")
        w = csv.writer(f)
        w.writerow(header)
        for i in range(T):
            row = [f"{t_ns[i] / 1e9:.6f}"]
            for j in range(J):
                for k in range(3):
                    row += [_g(a[i, j, k]), _g(s[i, j, k])]
            w.writerow(row)
    return T


def frame_rate(t_ns: np.ndarray) -> float:
    """Hz from the median frame interval (60 when fewer than two frames)."""
    if len(t_ns) < 2:
        return 60.0
    dt = np.median(np.diff(np.asarray(t_ns, np.int64))) / 1e9
    return float(1.0 / dt) if dt > 0 else 60.0


def pose_motion(
    name: str, t_ns: np.ndarray, joint_rotvec: np.ndarray, root_position_enu: np.ndarray | None = None
) -> Motion:
    """The body model animated by recorded poses (root at pelvis height when no root position was estimated)."""
    T = len(t_ns)
    if T == 0:
        raise ExportError(f"{name}: no pose frames to export")
    if root_position_enu is None or np.isnan(root_position_enu).any():
        root = np.tile([0.0, pelvis_height(), 0.0], (T, 1))
    else:
        root = np.asarray(root_position_enu, float) @ R_ENU_FROM_SMPL  # = R_smpl_from_enu @ p
    return Motion(name, frame_rate(t_ns), np.asarray(joint_rotvec, float).reshape(T, 24, 3), root, rest_offsets())


def write_pose_bvh(path: str | Path, motion: Motion) -> int:
    """BVH of the SMPL body (centimetres, ZXY), as :func:`imocap.core.mocap.bvh.motion_to_bvh`."""
    write_bvh(path, motion_to_bvh(motion), decimals=6)
    return motion.joint_rotvec.shape[0]


#: OpenSim coordinates written to .mot (Rajagopal/OpenSense names) ← (SMPL joint, SMPL axis, sign).
#: SMPL frame: x to the body's left, y up, z forward. Flexion is about the lateral axis (x), adduction
#: about the forward axis (z), rotation about the vertical axis (y), decomposed X-Z-Y as OpenSim's hip.
#: The signs follow OpenSim's (flexion forward positive, adduction toward the midline positive, knee
#: bent negative-to-positive as knee_angle); they are a first mapping, checked by the unit test on
#: single-axis rotations only, not against an OpenSim model's own inverse kinematics. The shoulders are
#: left out: SMPL's rest pose has the arms out sideways (T-pose), OpenSim's hangs them down, and that
#: change of reference is not done yet. Elbow flexion is about the vertical axis of the T-pose forearm.
MOT_COORDINATES: tuple[tuple[str, str, int, float], ...] = (
    ("hip_flexion_r", "right_hip", 0, -1.0),
    ("hip_adduction_r", "right_hip", 2, 1.0),
    ("hip_rotation_r", "right_hip", 1, 1.0),
    ("knee_angle_r", "right_knee", 0, 1.0),
    ("ankle_angle_r", "right_ankle", 0, -1.0),
    ("hip_flexion_l", "left_hip", 0, -1.0),
    ("hip_adduction_l", "left_hip", 2, -1.0),
    ("hip_rotation_l", "left_hip", 1, -1.0),
    ("knee_angle_l", "left_knee", 0, 1.0),
    ("ankle_angle_l", "left_ankle", 0, -1.0),
    ("lumbar_extension", "spine1", 0, -1.0),
    ("lumbar_bending", "spine1", 2, 1.0),
    ("lumbar_rotation", "spine1", 1, 1.0),
    ("elbow_flex_r", "right_elbow", 1, 1.0),
    ("elbow_flex_l", "left_elbow", 1, -1.0),
)


def mot_angles(joint_rotvec: np.ndarray) -> dict[str, np.ndarray]:
    """OpenSim coordinate → [T] degrees, from each joint's rotation as intrinsic X-Z-Y Euler angles in
    the SMPL frame (flexion, then adduction, then axial rotation, the order of OpenSim's hip)."""
    T = joint_rotvec.shape[0]
    rv = np.asarray(joint_rotvec, float).reshape(T, 24, 3)
    out: dict[str, np.ndarray] = {}
    euler_cache: dict[str, np.ndarray] = {}
    for coord, joint, axis, sign in MOT_COORDINATES:
        e = euler_cache.get(joint)
        if e is None:
            e = euler_cache[joint] = _euler_xzy(rv[:, JOINT_INDEX[joint]])
        # e[:, 0] about x, e[:, 1] about z, e[:, 2] about y
        col = {0: 0, 2: 1, 1: 2}[axis]
        out[coord] = np.degrees(sign * e[:, col])
    return out


def _euler_xzy(rotvec: np.ndarray) -> np.ndarray:
    """[T, 3] rad (about x, about z, about y), intrinsic X-Z-Y, from [T, 3] exp-maps."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(np.asarray(rotvec, float)).as_euler("XZY")


def write_mot(path: str | Path, t_ns: np.ndarray, joint_rotvec: np.ndarray, name: str = "imocap") -> int:
    """OpenSim motion file (.mot, version 1, inDegrees=yes): ``time`` in s from the first frame, then the
    coordinates of :data:`MOT_COORDINATES` in degrees. Returns the rows."""
    T = len(t_ns)
    if T == 0:
        raise ExportError(f"{name}: no pose frames to export")
    angles = mot_angles(np.asarray(joint_rotvec, float).reshape(T, 24, 3))
    cols = list(angles)
    t = (np.asarray(t_ns, np.int64) - int(t_ns[0])) / 1e9
    with open(path, "w") as f:
        f.write(f"{name}\nversion=1\nnRows={T}\nnColumns={len(cols) + 1}\ninDegrees=yes\nendheader\n")
        f.write("time\t" + "\t".join(cols) + "\n")
        for i in range(T):
            f.write(f"{t[i]:.6f}\t" + "\t".join(f"{angles[c][i]:.6f}" for c in cols) + "\n")
    return T


def _g(x: float) -> str:
    return "" if not np.isfinite(x) else f"{x:.6g}"
