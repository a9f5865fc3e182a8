"""Look-up maps of joint limits learned from motion capture (thesis §6.5.1, eq. 6.3–6.6).

For each limited joint (:data:`imocap.core.limits.axes.TWIST_AXIS`) the swing plane (s1, s2) ∈
[−180°, 180°]² is cut into a 1° grid (eq. 6.3). A bin is occupied when at least one training frame's
swing falls into it (eq. 6.4); each occupied bin keeps the least and greatest twist τ seen there
(eq. 6.5), rounded outwards to whole degrees. The bounds are then smoothed with a 3×3 Gaussian
kernel ([1, 2, 1]ᵀ[1, 2, 1] / 16) over the occupied neighbours; where smoothing would cut a bound
inside a training sample we keep the raw bound (so the smoothed bounds only widen, and every
training sample stays valid). ``is_valid`` is eq. 6.6, with an optional tolerance (below).

State (:class:`LimitMaps`): ``occupied`` [J, 360, 360] bool and ``tau_min_deg`` / ``tau_max_deg``
[J, 360, 360] int16 (degrees; meaningful where occupied), J = len(joints). Bin (i, k) covers
s1 ∈ [i − 180°, i − 179°), s2 ∈ [k − 180°, k − 179°) (180° itself goes to the last bin).

Tolerance: with ``tolerance_deg`` = t > 0 the maps are first widened (:meth:`LimitMaps.widened`):
a bin counts as occupied when an occupied bin lies within ⌈t⌉ bins of it (in s1 and s2), with the
twist envelope [min τ_min − t, max τ_max + t] over those neighbours. t = 0 is the thesis. The widened
maps are computed once per tolerance, so a look-up costs the same at any t.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from imocap.core.body.joints import JOINT_NAMES
from imocap.core.limits.axes import TWIST_AXIS, swing_twist_of_poses

#: Bins per swing axis (1° over [−180°, 180°]).
N_BINS = 360

#: Tolerance (°) the pose flag and ``imocap limits check`` use by default: 10° of swing and twist beyond the
#: learned region, chosen on the validation actor HDM05 dg (not in the maps' data): 84.2 / 89.8 / 90.6 / 99.8 %
#: of its joint-frames valid at 0 / 2 / 5 / 10°, the first to reach 99 % (docs/limits.md). Not chosen on the
#: test actors.
DEFAULT_TOLERANCE_DEG = 10.0

#: The maps shipped in the repository (rebuilt by ``imocap limits build``).
DEFAULT_MAPS_PATH = Path(__file__).with_name("maps.npz")

_GAUSS_3 = np.array([1.0, 2.0, 1.0]) / 4.0


def swing_bins(s1: np.ndarray, s2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Grid indices (i, k) [...] int of swings (s1, s2) [...] rad (eq. 6.3; values clipped to the grid)."""
    i = np.floor(np.degrees(s1) + 180.0).astype(np.int64)
    k = np.floor(np.degrees(s2) + 180.0).astype(np.int64)
    return np.clip(i, 0, N_BINS - 1), np.clip(k, 0, N_BINS - 1)


def _smooth_occupied(values: np.ndarray, occupied: np.ndarray) -> np.ndarray:
    """3×3 Gaussian average [360, 360] of ``values`` over occupied bins only (normalised convolution)."""
    num = np.where(occupied, values, 0.0).astype(float)
    den = occupied.astype(float)
    for axis in (0, 1):
        num = sum(w * np.roll(num, s, axis=axis) for w, s in zip(_GAUSS_3, (-1, 0, 1), strict=True))
        den = sum(w * np.roll(den, s, axis=axis) for w, s in zip(_GAUSS_3, (-1, 0, 1), strict=True))
    return np.where(occupied, num / np.maximum(den, 1e-12), 0.0)


def _joint_map(params: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(occupied, τ_min°, τ_max°) [360, 360] of one joint from its (s1, s2, τ) samples [N, 3] rad."""
    params = params[np.all(np.isfinite(params), axis=1)]
    i, k = swing_bins(params[:, 0], params[:, 1])
    flat = i * N_BINS + k
    tau = np.degrees(params[:, 2])
    lo = np.full(N_BINS * N_BINS, np.inf)
    hi = np.full(N_BINS * N_BINS, -np.inf)
    np.minimum.at(lo, flat, tau)
    np.maximum.at(hi, flat, tau)
    occupied = np.isfinite(lo).reshape(N_BINS, N_BINS)
    lo = np.floor(np.where(occupied, lo.reshape(N_BINS, N_BINS), 0.0))
    hi = np.ceil(np.where(occupied, hi.reshape(N_BINS, N_BINS), 0.0))
    lo = np.minimum(lo, np.floor(_smooth_occupied(lo, occupied)))
    hi = np.maximum(hi, np.ceil(_smooth_occupied(hi, occupied)))
    return occupied, lo.astype(np.int16), hi.astype(np.int16)


@dataclass
class LimitMaps:
    """Swing occupancy and twist bounds of each limited joint (see the module docstring for shapes)."""

    joints: tuple[int, ...]
    occupied: np.ndarray
    tau_min_deg: np.ndarray
    tau_max_deg: np.ndarray
    frames: int = 0
    _widened: dict = field(default_factory=dict, repr=False, compare=False)

    def slot(self, joint: int) -> int:
        """Row of SMPL joint ``joint`` in the arrays; a clear error when it has no map."""
        if joint not in self.joints:
            raise ValueError(f"joint {joint} ({JOINT_NAMES[joint]}) has no limit map")
        return self.joints.index(joint)

    def widened(self, tolerance_deg: float) -> LimitMaps:
        """These maps widened by ``tolerance_deg`` ≥ 0 (module docstring); cached per tolerance."""
        if tolerance_deg < 0:
            raise ValueError(f"tolerance must be ≥ 0°, got {tolerance_deg}")
        if tolerance_deg == 0:
            return self
        if tolerance_deg not in self._widened:
            self._widened[tolerance_deg] = _widen(self, tolerance_deg)
        return self._widened[tolerance_deg]

    def is_valid(
        self, joint: int, s1: np.ndarray, s2: np.ndarray, tau: np.ndarray, tolerance_deg: float = 0.0
    ) -> np.ndarray:
        """bool [...]: eq. 6.6 for SMPL joint ``joint`` at (s1, s2, τ) [...] rad, within ``tolerance_deg``."""
        maps = self.widened(tolerance_deg)
        m = self.slot(joint)
        tau_deg = np.degrees(np.asarray(tau, dtype=float))
        i, k = swing_bins(np.asarray(s1, dtype=float), np.asarray(s2, dtype=float))
        ok = maps.occupied[m, i, k] & (tau_deg >= maps.tau_min_deg[m, i, k])
        return ok & (tau_deg <= maps.tau_max_deg[m, i, k])

    def valid_poses(
        self, joint_rotvec: np.ndarray, tolerance_deg: float = 0.0, joints: tuple[int, ...] | None = None
    ) -> np.ndarray:
        """bool [T, len(joints)]: validity of ``joints`` (default: every mapped joint) of poses [T, 24, 3] rad."""
        joints = self.joints if joints is None else tuple(joints)
        slots = np.array([self.slot(j) for j in joints], dtype=np.int64)
        params = swing_twist_of_poses(joint_rotvec, joints)[:, list(joints)]
        maps = self.widened(tolerance_deg)
        i, k = swing_bins(params[..., 0], params[..., 1])
        tau_deg = np.degrees(params[..., 2])
        ok = maps.occupied[slots, i, k] & (tau_deg >= maps.tau_min_deg[slots, i, k])
        return ok & (tau_deg <= maps.tau_max_deg[slots, i, k])

    def save(self, path: Path) -> None:
        """Write the maps as a compressed npz (occupancy bit-packed, τ bounds only at occupied bins)."""
        occ = self.occupied.reshape(len(self.joints), -1)
        np.savez_compressed(
            path,
            joints=np.asarray(self.joints, dtype=np.int16),
            twist_axes=np.asarray([TWIST_AXIS[j] for j in self.joints]),
            occupied_bits=np.packbits(occ, axis=1),
            tau_min_deg=self.tau_min_deg.reshape(len(self.joints), -1)[occ],
            tau_max_deg=self.tau_max_deg.reshape(len(self.joints), -1)[occ],
            frames=np.int64(self.frames),
        )

    @classmethod
    def load(cls, path: Path = DEFAULT_MAPS_PATH) -> LimitMaps:
        """Read maps written by :meth:`save`; a clear error when the file is missing or stale."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no joint-limit maps at {path}: build them with 'imocap limits build'")
        with np.load(path) as z:
            joints = tuple(int(j) for j in z["joints"])
            if [str(a) for a in z["twist_axes"]] != [TWIST_AXIS[j] for j in joints]:
                raise ValueError(f"{path} was built with other twist axes: rebuild with 'imocap limits build'")
            n = N_BINS * N_BINS
            occ = np.unpackbits(z["occupied_bits"], axis=1, count=n).astype(bool)
            lo = np.zeros(occ.shape, dtype=np.int16)
            hi = np.zeros(occ.shape, dtype=np.int16)
            lo[occ], hi[occ] = z["tau_min_deg"], z["tau_max_deg"]
            shape = (len(joints), N_BINS, N_BINS)
            return cls(joints, occ.reshape(shape), lo.reshape(shape), hi.reshape(shape), int(z["frames"]))


def _shifted(a: np.ndarray, di: int, dk: int, fill) -> np.ndarray:
    """a [J, 360, 360] moved by (di, dk) bins (out[:, i, k] = a[:, i + di, k + dk]), ``fill`` off the grid."""
    out = np.full_like(a, fill)
    n = N_BINS
    out[:, max(0, -di) : n - max(0, di), max(0, -dk) : n - max(0, dk)] = a[
        :, max(0, di) : n - max(0, -di), max(0, dk) : n - max(0, -dk)
    ]
    return out


def _widen(maps: LimitMaps, tolerance_deg: float) -> LimitMaps:
    """Maps whose bins take the occupancy and the τ envelope of their ⌈t⌉-neighbourhood, ± t of twist."""
    r = int(np.ceil(tolerance_deg))
    big = np.int16(np.iinfo(np.int16).max)
    lo_src = np.where(maps.occupied, maps.tau_min_deg, big)
    hi_src = np.where(maps.occupied, maps.tau_max_deg, -big)
    occ = np.zeros_like(maps.occupied)
    lo, hi = np.full_like(lo_src, big), np.full_like(hi_src, -big)
    for di in range(-r, r + 1):
        for dk in range(-r, r + 1):
            occ |= _shifted(maps.occupied, di, dk, False)
            lo = np.minimum(lo, _shifted(lo_src, di, dk, big))
            hi = np.maximum(hi, _shifted(hi_src, di, dk, -big))
    t = tolerance_deg
    return LimitMaps(maps.joints, occ, np.where(occ, lo - t, 0.0), np.where(occ, hi + t, 0.0), maps.frames)


def build_maps(joint_rotvec: np.ndarray, joints: tuple[int, ...] = tuple(TWIST_AXIS)) -> LimitMaps:
    """Maps of ``joints`` (SMPL indices) from training poses ``joint_rotvec`` [T, 24, 3] rad."""
    if len(joint_rotvec) == 0:
        raise ValueError("no training frames to build joint-limit maps from")
    params = swing_twist_of_poses(joint_rotvec)
    parts = [_joint_map(params[:, j]) for j in joints]
    occ, lo, hi = (np.stack(p) for p in zip(*parts, strict=True))
    return LimitMaps(tuple(joints), occ, lo, hi, frames=len(joint_rotvec))
