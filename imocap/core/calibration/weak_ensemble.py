"""Five weak linear learners per sensor from one board recording (thesis §3.6.2, Fig. 3.8) and their mean.

Learner k (k = 0 … K−1) of every sensor, in this order (each step's module says how and what it fixes):

1. accelerometer bias from free fall k (mod the number of falls) (:mod:`.weak_acc`, step 1);
2. accelerometer S by the norm fit at all rests with that bias (:mod:`.weak_acc`, step 2);
3. gyroscope b = mean raw rate at the rests around turn-set triplet k, S_g by (3.5) from that triplet's
   whole turns, the turn axes from learner k's accelerometer (:mod:`.weak_gyro`); the triplets are the
   well-conditioned ones (|det| of their axes > 0.3) in a seeded random order, reused when fewer than K;
4. accelerometer S, b refined by (3.7) on a bootstrap resample of the consecutive-rest pairs, rotations from
   learner k's gyroscope, plus free fall k (:mod:`.weak_acc`, step 3);
5. magnetometer hard iron by (3.9) over the transitions' samples (:mod:`.weak_mag`), and the full model by
   (3.10) on a bootstrap resample of the transitions, rotations from learner k's gyroscope.

The ensemble's calibration is the learners' mean S and mean b; their spread (std) is one part of the
uncertainty (:mod:`.uncertainty`).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from imocap.core import rotations as rot
from imocap.core.calibration import weak_acc, weak_gyro, weak_mag
from imocap.core.calibration.gyro_integration import orientation_track, rotation_between
from imocap.core.calibration.protocol_check import check_protocol
from imocap.core.calibration.segmentation import Segment, Segmentation, segment
from imocap.core.calibration.triad import SensorCalibration, TriadCalibration
from imocap.core.recording import Recording

TRIADS = ("acc", "gyr", "mag")
GRAVITY = 9.81
Progress = Callable[[float, str], None]


@dataclass
class WeakEnsemble:
    """K weak learners of N sensors: S[triad] [K, N, 3, 3] and b[triad] [K, N, 3] (triad units)."""

    sensors: list[str]
    S: dict[str, np.ndarray]
    b: dict[str, np.ndarray]
    field_ut: float

    @property
    def n_learners(self) -> int:
        return self.S["acc"].shape[0]

    def learner(self, k: int) -> dict[str, SensorCalibration]:
        """Learner k as {sensor: SensorCalibration}."""
        return {
            name: SensorCalibration(**{t: TriadCalibration(self.S[t][k, s], self.b[t][k, s]) for t in TRIADS})
            for s, name in enumerate(self.sensors)
        }

    def mean(self) -> dict[str, SensorCalibration]:
        """The ensemble's calibration: mean S and mean b over the learners, {sensor: SensorCalibration}."""
        return {
            name: SensorCalibration(
                **{t: TriadCalibration(self.S[t][:, s].mean(axis=0), self.b[t][:, s].mean(axis=0)) for t in TRIADS}
            )
            for s, name in enumerate(self.sensors)
        }

    def spread(self, triad: str) -> tuple[np.ndarray, np.ndarray]:
        """Std over the learners: S [N, 3, 3] (dimensionless) and b [N, 3] (triad unit)."""
        return self.S[triad].std(axis=0), self.b[triad].std(axis=0)

    def inverse_arrays(self, triad: str) -> tuple[np.ndarray, np.ndarray]:
        """The learners as x = S⁻¹(y − b): S_inv [N, K, 3, 3] and b [N, K, 3] (sensor-first, as the two-tier
        model's TriadProblem takes them)."""
        return np.linalg.inv(self.S[triad]).transpose(1, 0, 2, 3), self.b[triad].transpose(1, 0, 2)


def rest_means(x: np.ndarray, rests: list[Segment]) -> np.ndarray:
    """[P, N, 3]: the mean of x [T, N, 3] over each rest's averaging window (NaN skipped)."""
    return np.array([np.nanmean(x[r.use[0] : r.use[1]], axis=0) for r in rests])


def calibrate_triad(S: np.ndarray, b: np.ndarray, y: np.ndarray) -> np.ndarray:
    """x = S⁻¹(y − b) for N sensors: S [N, 3, 3], b [N, 3], y [T, N, 3] → [T, N, 3]."""
    return np.einsum("nij,tnj->tni", np.linalg.inv(S), y - b)


def turn_span(seg: Segmentation, turns: Segment) -> tuple[float, float]:
    """[start, stop) (fractional samples) of a turn set's whole turns: from the end of the rest before to the
    last full turn's end (into the rest after when the board stopped on a full turn)."""
    before, after = seg.neighbours(turns)
    end = turns.turn_ends[-1]
    return float(before.use[1]), float(after.use[0]) if end >= turns.stop else end


def turn_triplets(directions: np.ndarray, n: int, rng: np.random.Generator) -> list[tuple[int, int, int]]:
    """n triplets of turn sets with well-conditioned axes (|det| > 0.3), seeded order; directions [K, 3] unit."""
    good = [
        c for c in itertools.combinations(range(len(directions)), 3) if abs(np.linalg.det(directions[list(c)])) > 0.3
    ]
    if not good:
        raise ValueError("gyro (3.5): no three turn sets have non-coplanar axes")
    order = rng.permutation(len(good))
    return [good[order[k % len(good)]] for k in range(n)]


def fit_weak_ensemble(
    rec: Recording,
    seg: Segmentation | None = None,
    *,
    n_learners: int = 5,
    seed: int = 0,
    field_ut: float | None = None,
    gravity: float = GRAVITY,
    progress: Progress | None = None,
) -> WeakEnsemble:
    """The K = n_learners weak learners of every sensor of a board recording (see the module docstring).

    seg: its segmentation (default: :func:`.segmentation.segment`); field_ut: the local field intensity (µT;
    default: meta['earth_field_ut'] of a simulated recording, else the raw norm after the hard iron);
    gravity: m/s². Raises ProtocolMissing when a protocol step is missing.
    """
    report = progress or (lambda f, m: None)
    seg = seg or segment(rec.acc, rec.gyr, rec.mag, rec.rate_hz)
    check_protocol(rec.acc, seg)
    rng = np.random.default_rng(seed)
    dt = 1.0 / rec.rate_hz
    rests, falls, turns = seg.of_kind("rest"), seg.of_kind("fall"), seg.of_kind("turns")
    acc_rest, gyr_rest, mag_rest = (rest_means(x, rests) for x in (rec.acc, rec.gyr, rec.mag))
    ff = np.array([rec.acc[f.use[0] : f.use[1]].mean(axis=0) for f in falls])  # [F, N, 3]
    pairs = [(k, k + 1) for k in range(len(rests) - 1) if seg.neighbours(rests[k])[1].kind in ("transition", "turns")]
    transitions = seg.of_kind("transition")
    dyn = np.concatenate([rec.mag[t.start : t.stop] for t in transitions])
    n, K = len(rec.sensors), n_learners
    S = {t: np.empty((K, n, 3, 3)) for t in TRIADS}
    b = {t: np.empty((K, n, 3)) for t in TRIADS}
    b["mag"][:] = np.array([weak_mag.hard_iron_minmax(dyn[:, s]) for s in range(n)])
    field = field_ut or rec.meta.get("earth_field_ut")
    field = (
        float(field)
        if field
        else float(np.median([weak_mag.field_norm_after_hard_iron(dyn[:, s], b["mag"][0, s]) for s in range(n)]))
    )
    up = np.array([acc_rest[rests.index(seg.neighbours(t)[0])][0] for t in turns])
    triplets = turn_triplets(up / np.linalg.norm(up, axis=-1, keepdims=True), K, rng)
    for k in range(K):
        report(k / K, f"weak learner {k + 1}/{K}")
        b_acc = ff[k % len(ff)]
        acc0 = [weak_acc.norm_fit_given_bias(acc_rest[:, s], b_acc[s], gravity) for s in range(n)]
        S_acc0 = np.array([c.S for c in acc0])
        S["gyr"][k], b["gyr"][k] = _gyro_learner(rec, seg, turns, triplets[k], S_acc0, b_acc, gyr_rest, rests, dt)
        gyr_cal = calibrate_triad(S["gyr"][k], b["gyr"][k], rec.gyr)
        S["acc"][k], b["acc"][k] = _acc_learner(
            seg, rests, pairs, acc_rest, ff[[k % len(ff)]], gyr_cal, dt, gravity, rng
        )
        S["mag"][k], b["mag"][k] = _mag_learner(rec, seg, transitions, mag_rest, gyr_cal, dt, field, rng)
    report(1.0, "weak learners done")
    return WeakEnsemble(list(rec.sensors), S, b, field)


def _gyro_learner(rec, seg, turns, triplet, S_acc, b_acc, gyr_rest, rests, dt):
    around = sorted({rests.index(r) for i in triplet for r in seg.neighbours(turns[i])})
    bias = gyr_rest[around].mean(axis=0)  # [N, 3]
    v, u, angle = [], [], []
    for i in triplet:
        a, z = turn_span(seg, turns[i])
        lo, hi = int(np.floor(a)), int(np.ceil(z)) + 1
        acc_cal = calibrate_triad(S_acc, b_acc, rec.acc[lo:hi])
        v_i = weak_gyro.turn_integral(rec.gyr, bias, dt, a, z)
        u_i = weak_gyro.turn_axis(np.concatenate([np.zeros((lo, *acc_cal.shape[1:])), acc_cal]), rec.gyr, bias, a, z)
        v.append(v_i)
        u.append(u_i)
        angle.append(2 * np.pi * len(turns[i].turn_ends) * weak_gyro.turn_sign(v_i, u_i))
    v, u, angle = np.array(v), np.array(u), np.array(angle)  # [3, N, 3], [3, N, 3], [3, N]
    S = np.array([weak_gyro.gyro_scale_from_turns(v[:, s], u[:, s], angle[:, s]) for s in range(v.shape[1])])
    return S, bias


def _acc_learner(seg, rests, pairs, acc_rest, ff, gyr_cal, dt, gravity, rng):
    chosen = [pairs[i] for i in rng.integers(0, len(pairs), len(pairs))]
    R = np.array([rotation_between(gyr_cal, dt, rests[i].use[1], rests[j].use[0]) for i, j in chosen])  # [K, N, 3, 3]
    R_to_from = np.swapaxes(R, -1, -2)
    i_from, i_to = [i for i, _ in chosen], [j for _, j in chosen]
    out = [
        weak_acc.refine_between_positions(
            acc_rest[i_from, s], acc_rest[i_to, s], R_to_from[:, s], ff[:, s], acc_rest[:, s], gravity
        )
        for s in range(acc_rest.shape[1])
    ]
    return np.array([c.S for c in out]), np.array([c.b for c in out])


def _mag_learner(rec, seg, transitions, mag_rest, gyr_cal, dt, field, rng, stride: int = 5):
    rests = seg.of_kind("rest")
    chosen = [transitions[i] for i in rng.integers(0, len(transitions), len(transitions))]
    y_ref, y, R = [], [], []
    for t in chosen:
        before, after = seg.neighbours(t)
        a, z = before.use[1], after.use[0]
        q = orientation_track(gyr_cal[a : z + 1], dt)  # q_ref_from_sensor at samples a … z
        idx = np.concatenate([np.arange(t.start - a, t.stop - a, stride), [z - a]])
        R.append(np.swapaxes(rot.to_matrix(q[idx]), -1, -2))  # R_{t←ref} [L, N, 3, 3]
        y.append(rec.mag[a + idx])
        y_ref.append(np.broadcast_to(mag_rest[rests.index(before)], (len(idx), *mag_rest.shape[1:])))
    y_ref, y, R = np.concatenate(y_ref), np.concatenate(y), np.concatenate(R)
    out = [weak_mag.fit_rotation_model(y_ref[:, s], y[:, s], R[:, s], field, mag_rest[:, s]) for s in range(y.shape[1])]
    return np.array([c.S for c in out]), np.array([c.b for c in out])
