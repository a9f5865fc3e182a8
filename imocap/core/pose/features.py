"""What the pose model sees and says: segment orientations → network inputs, network outputs → 24 joints.

The one contract between training (imocap.train) and serving (imocap.core.pose, services/pose).

Inputs (thesis eq. 7.1, 7.2c–d, §7.4.5). The five end segments (wrists' forearms, lower legs, head)
relative to the root (pelvis) segment, ``q_root_from_segment = q_world_from_root⁻¹ · q_world_from_segment``.
That relative rotation does not depend on the world frame or the subject's heading. Eq. 7.2d's R^TG
re-expresses it on axes that put the indeterminate case of the 6-parameter form (|r31| = 1: the
segment's first axis along the root's third) where bodies rarely go: we write it on the root's
"ENU-like" axes (x the body's right, y forward, z up, the basis change ``R_ENU_FROM_SMPL``), so the
indeterminate case is a segment's rightward axis pointing straight up from the pelvis — an arm
abducted to vertical, never a leg or the head. The thesis puts it on the SMPL axes (x left, y up,
z forward), where an arm raised forward — a common pose — is indeterminate.

* ``6param``: per segment the thesis 6-parameter form → [T, 30].
* ``3param_rate``: per segment the last row (pitch/roll relative to the root's vertical, magnetometer
  free: unchanged by a yaw offset of the segment) and the segment's angular rate relative to the root,
  from consecutive frames, in rad/s scaled by ``RATE_SCALE`` → [T, 30].
* ``6d``: Zhou's 6D (ablation) → [T, 30].
* ``dip``: the DIP-style baseline's input (DIP-IMU, Huang et al. 2018), :func:`dip_inputs` → [T, 60]:
  DIP's normalisation by the root sensor, ``R_root⁻¹ R_s`` and ``R_root⁻¹ (a_s − a_root)``, leaves the
  root's own entries constant (identity, zero), so the input is the five end segments' 3×3 matrices
  (row-major, on the same root axes as above) then their accelerations in m/s² / ``ACC_SCALE``. It needs
  sensor accelerations (``acc_world``; synthesised for training by
  :mod:`imocap.core.dataset.accelerations`).

Outputs: ``[T, 45]`` exponential maps (rad) of the 15 major SMPL joints ``MAJOR_JOINTS`` in that order
(§7.5.3); the other 9 joints are identity, except the root (pelvis, joint 0), whose rotation in the
SMPL world frame comes straight from the pelvis segment (the network predicts root-relative pose only).
"""

from __future__ import annotations

import numpy as np

from imocap.core import representations as rep
from imocap.core import rotations as rot
from imocap.core.body.joints import MAJOR_JOINTS, N_JOINTS
from imocap.core.body.motion import Q_ENU_FROM_SMPL
from imocap.core.body.sites import SENSOR_NAMES

ROOT_SENSOR = "pelvis"
#: The five end segments' sensors in input order.
INPUT_SENSORS: tuple[str, ...] = ("left_wrist", "right_wrist", "left_lower_leg", "right_lower_leg", "head")
INPUT_KINDS: tuple[str, ...] = ("6param", "3param_rate", "6d", "dip")
#: Input width of the BiRAE kinds (6param, 3param_rate, 6d); :func:`n_inputs` gives any kind's.
N_INPUTS = 30
#: Input width of kind ``dip``: five 3×3 rotation matrices and five accelerations.
N_INPUTS_DIP = 5 * 9 + 5 * 3
#: Accelerations (m/s²) are divided by this so that they share the rotation entries' range.
ACC_SCALE = 10.0
N_OUTPUTS = 3 * len(MAJOR_JOINTS)
#: Angular rates (rad/s) are divided by this so that they share the orientation parameters' range.
RATE_SCALE = 10.0


class FeatureError(ValueError):
    """The segment orientations cannot be turned into model inputs; the message says why."""


def sensor_order(sensors) -> tuple[list[int], int]:
    """Indices of INPUT_SENSORS and of the root in ``sensors`` (names); FeatureError if one is missing."""
    names = [str(s) for s in sensors]
    missing = [s for s in (*INPUT_SENSORS, ROOT_SENSOR) if s not in names]
    if missing:
        raise FeatureError(
            f"the pose model needs segments of the sensors {', '.join(missing)} (have: {', '.join(names)})"
        )
    return [names.index(s) for s in INPUT_SENSORS], names.index(ROOT_SENSOR)


def root_relative(q_world_from_segment: np.ndarray, sensors=SENSOR_NAMES) -> np.ndarray:
    """[..., 5, 4] end segments relative to the root, on the root's ENU-like axes (see module doc).

    q_world_from_segment: [..., S, 4] segment orientations of the sensors named ``sensors`` ([S]).
    """
    idx, root = sensor_order(sensors)
    q = rot.normalize(np.asarray(q_world_from_segment, dtype=float))
    q_root_from_seg = rot.mul(rot.conj(q[..., root : root + 1, :]), q[..., idx, :])
    return rot.mul(rot.mul(Q_ENU_FROM_SMPL, q_root_from_seg), rot.conj(Q_ENU_FROM_SMPL))


def n_inputs(kind: str) -> int:
    """Input width of kind ``kind`` (30, or 60 for ``dip``)."""
    if kind not in INPUT_KINDS:
        raise FeatureError(f"unknown input kind '{kind}' (known: {', '.join(INPUT_KINDS)})")
    return N_INPUTS_DIP if kind == "dip" else N_INPUTS


def model_inputs(
    q_world_from_segment: np.ndarray, kind: str = "6param", sensors=SENSOR_NAMES, rate_hz=60.0, acc_world=None
):
    """Network inputs float32 [..., T, n_inputs(kind)] from segment orientations [..., T, S, 4] at ``rate_hz``.

    acc_world: [..., T, S, 3] m/s² sensor free accelerations (ENU), needed by kind ``dip`` only."""
    n_inputs(kind)
    if kind == "dip":
        if acc_world is None:
            raise FeatureError("input kind 'dip' needs the sensors' accelerations (acc_world)")
        return dip_inputs(q_world_from_segment, acc_world, sensors)
    q = root_relative(q_world_from_segment, sensors)  # [..., T, 5, 4]
    if kind == "6param":
        x = rep.to_6param(q)
    elif kind == "6d":
        x = rep.to_6d(q)
    else:
        x = np.concatenate([rep.to_3param(q), relative_rate(q, rate_hz) / RATE_SCALE], axis=-1)
    return x.reshape(*x.shape[:-2], N_INPUTS).astype(np.float32)


def dip_inputs(q_world_from_segment: np.ndarray, acc_world: np.ndarray, sensors=SENSOR_NAMES) -> np.ndarray:
    """float32 [..., T, 60] DIP-style inputs (see module doc) from orientations [..., T, S, 4] and
    free accelerations [..., T, S, 3] m/s² (ENU) of the sensors named ``sensors``.

    Columns 0–44: per end segment (INPUT_SENSORS order) R_root⁻¹ R_s row-major; 45–59: per end
    segment R_root⁻¹ (a_s − a_root) / ACC_SCALE; both on the root's ENU-like axes."""
    q = np.asarray(q_world_from_segment, dtype=float)
    acc = np.asarray(acc_world, dtype=float)
    if acc.shape[:-1] != q.shape[:-1] or acc.shape[-1] != 3:
        raise FeatureError(
            f"acc_world must be [..., T, S, 3] beside orientations {list(q.shape)}, got {list(acc.shape)}"
        )
    idx, root = sensor_order(sensors)
    q_root = rot.normalize(q[..., root : root + 1, :])
    a_root = rot.rotate(rot.conj(q_root), acc[..., idx, :] - acc[..., root : root + 1, :])
    a_axes = rot.rotate(Q_ENU_FROM_SMPL, a_root) / ACC_SCALE  # [..., T, 5, 3]
    R = rot.to_matrix(root_relative(q, sensors))  # [..., T, 5, 3, 3]
    ori = R.reshape(*R.shape[:-3], 45)
    return np.concatenate([ori, a_axes.reshape(*a_axes.shape[:-2], 15)], axis=-1).astype(np.float32)


def relative_rate(q: np.ndarray, rate_hz: float) -> np.ndarray:
    """[..., T, K, 3] rad/s body-frame rate of each [..., T, K, 4] orientation from consecutive frames.

    Frame t uses frames t-1 → t (frame 0 repeats frame 1's rate, or zero for a single frame)."""
    if q.shape[-3] < 2:
        return np.zeros((*q.shape[:-1], 3))
    w = rot.relative_rate(q[..., :-1, :, :], q[..., 1:, :, :], 1.0 / rate_hz)
    return np.concatenate([w[..., :1, :, :], w], axis=-3)


def joint_rotvec(mu: np.ndarray, q_world_from_root: np.ndarray | None = None) -> np.ndarray:
    """[..., 24, 3] rad SMPL joint exp-maps from network outputs mu [..., 45].

    q_world_from_root: [..., 4] pelvis segment orientation (ENU); gives joint 0, the root's rotation
    in the SMPL world frame. None leaves the root at identity.
    """
    mu = np.asarray(mu, dtype=float)
    out = np.zeros((*mu.shape[:-1], N_JOINTS, 3))
    out[..., list(MAJOR_JOINTS), :] = mu.reshape(*mu.shape[:-1], len(MAJOR_JOINTS), 3)
    if q_world_from_root is not None:
        out[..., 0, :] = rot.as_rotvec(rot.mul(rot.conj(Q_ENU_FROM_SMPL), q_world_from_root))
    return out


def targets(joint_rotvec_24: np.ndarray) -> np.ndarray:
    """float32 [..., 45] training targets: the 15 major joints' exp-maps from [..., 24, 3] rad."""
    y = np.asarray(joint_rotvec_24)[..., list(MAJOR_JOINTS), :]
    return y.reshape(*y.shape[:-2], N_OUTPUTS).astype(np.float32)
