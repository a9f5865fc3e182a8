"""Put a moving body on the floor: root height from foot contact, root travel from no-slip of the stance foot.

Given joint rotations (root rotation included) the root position is not free: the lowest parts of
the feet touch the floor (y = 0) and a foot that bears weight does not slide. Each foot has three
contact points — heel (under the ankle, behind it), ball (under the toe joint) and toe tip. Their
heights above the floor decide which carry weight, through soft-min weights
w_p = softmax(−h_p / τ) with τ = 1 mm: the root is lifted so the weighted contact height
is 0, and moved horizontally so the weighted contact points do not move. Walking then advances the
pelvis by the stride the legs make, pelvis bob and sway come out of the leg geometry, and the gait
speed follows from the joint angles (gait.py scales the stride to reach a requested speed).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, filtfilt

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_INDEX
from imocap.core.body.kinematics import forward_kinematics

#: Soft-min temperature (m): contact points more than ~3τ above the lowest carry almost no weight.
CONTACT_TAU_M = 0.001

#: Low-pass cutoff (Hz) applied to the root path when a frame rate is given.
SMOOTH_HZ = 5.0

CONTACT_NAMES = ("left_heel", "left_ball", "left_toe", "right_heel", "right_ball", "right_toe")


def contact_points(offsets: np.ndarray, pelvis_height_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Foot contact points in their joints' frames.

    offsets: [24, 3] m rest offsets; pelvis_height_m: pelvis height in the rest pose (m).
    Returns (joints [6] joint indices, local [6, 3] m positions in those joints' frames), in the order
    of ``CONTACT_NAMES``: heel in the ankle frame; ball and toe tip in the foot (toe-joint) frame. In
    the rest pose with the pelvis at ``pelvis_height_m`` every point lies on the floor.
    """
    off = np.asarray(offsets, dtype=float)
    joints, local = [], []
    for side in ("left", "right"):
        hip, knee, ankle, foot = (JOINT_INDEX[f"{side}_{n}"] for n in ("hip", "knee", "ankle", "foot"))
        ankle_h = max(pelvis_height_m + off[hip, 1] + off[knee, 1] + off[ankle, 1], 0.005)
        foot_h = max(ankle_h + off[foot, 1], 0.005)
        foot_len = max(float(np.hypot(off[foot, 2], off[foot, 0])), 0.02)
        joints += [ankle, foot, foot]
        local += [
            [0.0, -ankle_h, -0.4 * foot_len],  # heel, behind the ankle joint
            [0.0, -foot_h, 0.0],  # ball, under the toe joint
            [0.0, -foot_h, 0.45 * foot_len],  # toe tip
        ]
    return np.array(joints), np.array(local)


def contact_positions(q_world: np.ndarray, pos: np.ndarray, offsets: np.ndarray, pelvis_height_m: float) -> np.ndarray:
    """[T, 6, 3] m: world positions of the six contact points from FK results q_world [T,24,4], pos [T,24,3]."""
    joints, local = contact_points(offsets, pelvis_height_m)
    return pos[:, joints] + rot.rotate(q_world[:, joints], local)


def contact_weights(heights: np.ndarray, tau: float = CONTACT_TAU_M) -> np.ndarray:
    """Soft-min weights [T, 6] (rows sum to 1) of contact-point heights [T, 6] m."""
    h = np.asarray(heights, dtype=float)
    z = -(h - h.min(axis=-1, keepdims=True)) / tau
    w = np.exp(z)
    return w / w.sum(axis=-1, keepdims=True)


def ground_root(
    joint_q: np.ndarray,
    offsets: np.ndarray,
    pelvis_height_m: float,
    start_xz: tuple[float, float] = (0.0, 0.0),
    travel: bool = True,
    tau: float = CONTACT_TAU_M,
    rate_hz: float | None = None,
    smooth_hz: float = SMOOTH_HZ,
) -> np.ndarray:
    """Root positions [T, 3] m (SMPL world, y up) that keep the feet on the floor and the stance foot still.

    joint_q: [T, 24, 4] q_parent_from_joint (the root rotation decides heading and pelvis tilt);
    offsets: [24, 3] m; pelvis_height_m: rest pelvis height (defines the contact points);
    start_xz: root (x, z) at frame 0; travel: False keeps the root's x, z at ``start_xz`` (only the
    height is solved). Frame-rate independent: the no-slip step uses the motion between frames.
    rate_hz and smooth_hz: when both are given, the root path is low-pass filtered (zero phase,
    2nd-order Butterworth at ``smooth_hz``) — the heel pad and soft tissue do the same to the sharp
    changes of contact at heel strike; feet then sink or slide by a few mm at most (tested).
    """
    joint_q = np.asarray(joint_q, dtype=float)
    qw, pos = forward_kinematics(joint_q, offsets)
    P = contact_positions(qw, pos, offsets, pelvis_height_m)  # relative to the root
    w = contact_weights(P[..., 1], tau)
    T = joint_q.shape[0]
    root = np.zeros((T, 3))
    root[:, 1] = -np.sum(w * P[..., 1], axis=-1)
    root[:, 0], root[:, 2] = start_xz
    if travel and T > 1:
        dP = np.diff(P[..., [0, 2]], axis=0)  # [T-1, 6, 2]
        w_mid = 0.5 * (w[1:] + w[:-1])
        step = -np.sum(w_mid[..., None] * dP, axis=1)  # [T-1, 2]
        root[1:, 0] += np.cumsum(step[:, 0])
        root[1:, 2] += np.cumsum(step[:, 1])
    if rate_hz is not None and smooth_hz and T > 12 and smooth_hz < 0.45 * rate_hz:
        b, a = butter(2, smooth_hz / (0.5 * rate_hz))
        root = filtfilt(b, a, root, axis=0, padtype="constant")
    return root


def stance_slip(
    joint_q: np.ndarray, root_pos: np.ndarray, offsets: np.ndarray, pelvis_height_m: float, rate_hz: float
) -> tuple[np.ndarray, np.ndarray]:
    """Diagnostics: (weights [T, 6], horizontal speed [T-1, 6] m/s) of the contact points in the world.

    A foot that carries weight (weight near 1 on its points) should have speed near 0.
    """
    qw, pos = forward_kinematics(joint_q, offsets, root_pos)
    P = contact_positions(qw, pos, offsets, pelvis_height_m)
    w = contact_weights(P[..., 1])
    v = np.linalg.norm(np.diff(P[..., [0, 2]], axis=0), axis=-1) * rate_hz
    return w, v
