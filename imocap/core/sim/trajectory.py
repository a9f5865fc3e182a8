"""A motion as continuous trajectories: sensor poses, rates and accelerations at any time.

The MOTION is interpolated, never the signals: every joint's parent-relative rotation follows a
C² rotation spline through the motion's frames (:mod:`imocap.core.sim.rotation_spline`), the root
position a cubic spline (not-a-knot). Forward kinematics then runs on the interpolated joints at the
requested times, carrying angular rate, angular acceleration and linear acceleration down the tree
analytically (rigid-body kinematics), so that the gyroscope is exactly the rate of the recorded
orientation and the accelerometer exactly the second derivative of the recorded position::

    q_j = q_p ⊗ ℓ_j                       ω_j = ω_p + R_j ω_ℓj
    α_j = α_p + ω_p × (R_j ω_ℓj) + R_j α_ℓj
    r = R_p o_j,  p_j = p_p + r,          a_j = a_p + α_p × r + ω_p × (ω_p × r)

(ℓ_j: joint j's rotation relative to its parent p; ω_ℓj, α_ℓj its body rate and rate derivative
from the spline; o_j the rest offset; world quantities in ENU.) A sensor at offset r_s on
segment j has a_s = a_j + α_j × r_s + ω_j × (ω_j × r_s).

World frame: the motion lives in the SMPL world (x left, y up, z forward); the sensors' world is
ENU. ``q_enu_from_smpl = q_heading ⊗ Q_ENU_FROM_SMPL``, with ``heading_deg`` a rotation about
ENU up (counter-clockwise seen from above: +90° turns a subject facing north to face west).
The floor of the motion (SMPL y = 0) is ENU z = 0.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from imocap.core import rotations as rot
from imocap.core.body.joints import N_JOINTS, PARENTS
from imocap.core.body.motion import Q_ENU_FROM_SMPL, Motion
from imocap.core.body.sites import DEFAULT_SITES, SensorSite
from imocap.core.sim.rotation_spline import RotationSpline

#: Samples evaluated at once: small enough that the [CHUNK, 16, 4] temporaries stay in cache
#: (measured: 2000 runs 1.6× faster than 20000).
CHUNK = 2_000


def q_enu_from_smpl(heading_deg: float = 0.0) -> np.ndarray:
    """[4] q_enu_from_smpl including a heading rotation about ENU up (deg, counter-clockwise)."""
    q_heading = rot.from_rotvec(np.array([0.0, 0.0, np.deg2rad(heading_deg)]))
    return rot.mul(q_heading, Q_ENU_FROM_SMPL)


def needed_joints(sites: Sequence[SensorSite]) -> list[int]:
    """Sorted SMPL indices of every segment carrying a sensor and all their ancestors."""
    need: set[int] = set()
    for s in sites:
        j = s.segment_index
        while j >= 0 and j not in need:
            need.add(j)
            j = PARENTS[j]
    return sorted(need)


@dataclass
class SensorKinematics:
    """Exact kinematics of S sensors at N instants (ENU world, SI units).

    q_world_from_sensor [N, S, 4]; q_world_from_segment [N, S, 4] (segment carrying each sensor);
    pos_world [N, S, 3] m; omega_world [N, S, 3] rad/s (angular rate of the sensor, world axes);
    acc_world [N, S, 3] m/s² (second derivative of pos_world, gravity not included);
    joint_rotvec [N, 24, 3] rad, SMPL-frame parent-relative rotations (None unless asked for);
    root_pos [N, 3] m, pelvis position in the SMPL world frame.
    """

    q_world_from_sensor: np.ndarray
    q_world_from_segment: np.ndarray
    pos_world: np.ndarray
    omega_world: np.ndarray
    acc_world: np.ndarray
    joint_rotvec: np.ndarray | None
    root_pos: np.ndarray


class MotionTrajectory:
    """Continuous-time version of a Motion: splines through its frames, evaluated at any time.

    motion: the Motion (its rate sets the knot spacing); sites: sensor sites (names, mounting);
    heading_deg: extra rotation about ENU up. Valid times: [0, motion.duration_s] s from the first
    frame (the last frame interval continues at the final rate).
    """

    def __init__(self, motion: Motion, sites: Sequence[SensorSite] = DEFAULT_SITES, heading_deg: float = 0.0):
        if motion.n_frames < 4:
            raise ValueError(f"motion '{motion.name}' has {motion.n_frames} frames; at least 4 are needed")
        self.motion = motion
        self.sites = tuple(sites)
        self.q_world_from_smpl = q_enu_from_smpl(heading_deg)
        self.R_world_from_smpl = rot.to_matrix(self.q_world_from_smpl)
        dt = 1.0 / motion.rate_hz
        self.joint_spline = RotationSpline.fit(motion.joint_quats(), dt)  # [M+3, 24, 4] control points
        self.root_spline = CubicSpline(motion.times_s, motion.root_pos, axis=0, bc_type="not-a-knot")
        self.needed = needed_joints(self.sites)
        self._local_pos = np.stack([s.position_in_segment(motion.offsets) for s in self.sites])  # [S, 3]
        self._q_mount = rot.normalize(np.array([s.q_segment_from_sensor for s in self.sites], dtype=float))

    @property
    def duration_s(self) -> float:
        """Longest time span that may be evaluated (s): the motion's duration."""
        return self.motion.duration_s

    def _spline_subset(self, joints: list[int]) -> RotationSpline:
        sp = self.joint_spline
        return RotationSpline(sp.control[:, joints], sp.omega[:, joints], sp.dt_s, sp.t0_s, sp.n_keys)

    def kinematics(
        self,
        t_s: np.ndarray,
        joint_truth: bool = True,
        progress: Callable[[float], None] | None = None,
    ) -> SensorKinematics:
        """Sensor kinematics at times t_s [N] (s from the motion's first frame), evaluated in chunks.

        joint_truth: also return every joint's interpolated rotation [N, 24, 3];
        progress: called with the fraction done after each chunk.
        """
        t_s = np.asarray(t_s, dtype=float)
        if t_s.size and (t_s.min() < -1e-9 or t_s.max() > self.duration_s + 1e-9):
            raise ValueError(
                f"times {t_s.min():.3f}–{t_s.max():.3f} s are outside motion '{self.motion.name}' "
                f"(0–{self.duration_s:.3f} s)"
            )
        n, n_s = t_s.shape[0], len(self.sites)
        out = SensorKinematics(
            q_world_from_sensor=np.empty((n, n_s, 4)),
            q_world_from_segment=np.empty((n, n_s, 4)),
            pos_world=np.empty((n, n_s, 3)),
            omega_world=np.empty((n, n_s, 3)),
            acc_world=np.empty((n, n_s, 3)),
            joint_rotvec=np.empty((n, N_JOINTS, 3)) if joint_truth else None,
            root_pos=np.empty((n, 3)),
        )
        need_spline = self._spline_subset(self.needed)
        other = [j for j in range(N_JOINTS) if j not in self.needed]
        other_spline = self._spline_subset(other) if joint_truth and other else None
        for a in range(0, n, CHUNK):
            b = min(n, a + CHUNK)
            self._chunk(t_s[a:b], need_spline, other, other_spline, out, slice(a, b))
            if progress is not None:
                progress(b / n)
        return out

    def _chunk(self, t, need_spline, other, other_spline, out: SensorKinematics, sl: slice) -> None:
        q_loc, w_loc, a_loc = need_spline.evaluate(t)  # [n, J, 4], [n, J, 3] body rates of ℓ_j
        root = self.root_spline(t)
        out.root_pos[sl] = root
        Rw = self.R_world_from_smpl
        q_w: dict[int, np.ndarray] = {}
        w_w: dict[int, np.ndarray] = {}
        al_w: dict[int, np.ndarray] = {}
        p_w: dict[int, np.ndarray] = {}
        acc_w: dict[int, np.ndarray] = {}
        for k, j in enumerate(self.needed):
            p = PARENTS[j]
            if p < 0:
                q = rot.mul(self.q_world_from_smpl, q_loc[:, k])
                w_w[j] = rot.rotate(q, w_loc[:, k])
                al_w[j] = rot.rotate(q, a_loc[:, k])
                p_w[j] = root @ Rw.T
                acc_w[j] = self.root_spline(t, 2) @ Rw.T
            else:
                q = rot.mul(q_w[p], q_loc[:, k])
                w_rel = rot.rotate(q, w_loc[:, k])
                w_w[j] = w_w[p] + w_rel
                al_w[j] = al_w[p] + rot.cross(w_w[p], w_rel) + rot.rotate(q, a_loc[:, k])
                r = rot.rotate(q_w[p], self.motion.offsets[j])
                p_w[j] = p_w[p] + r
                acc_w[j] = acc_w[p] + rot.cross(al_w[p], r) + rot.cross(w_w[p], rot.cross(w_w[p], r))
            q_w[j] = q
        for s, site in enumerate(self.sites):
            j = site.segment_index
            r = rot.rotate(q_w[j], self._local_pos[s])
            out.q_world_from_segment[sl, s] = q_w[j]
            out.q_world_from_sensor[sl, s] = rot.mul(q_w[j], self._q_mount[s])
            out.pos_world[sl, s] = p_w[j] + r
            out.omega_world[sl, s] = w_w[j]
            out.acc_world[sl, s] = acc_w[j] + rot.cross(al_w[j], r) + rot.cross(w_w[j], rot.cross(w_w[j], r))
        if out.joint_rotvec is not None:
            out.joint_rotvec[sl][:, self.needed] = rot.as_rotvec(q_loc)
            if other_spline is not None:
                out.joint_rotvec[sl][:, other] = rot.as_rotvec(other_spline.orientation(t))
