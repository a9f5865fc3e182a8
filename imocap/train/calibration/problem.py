"""One triad of a rigid board as the two-tier model sees it (numpy in, no torch here).

A board carries N sensors; each has one triad of the kind named by ``triad``. Samples are aligned in
time across the sensors (one clock per board, as the protocol recording has). Segment labels mark
every sample as static, dynamic, part of a full level turn (protocol #1) or free fall (protocol #2).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Segment label codes of ``TriadProblem.labels``.
STATIC, DYNAMIC, TURN, FREE_FALL = 0, 1, 2, 3
SEGMENT_NAMES = {STATIC: "static", DYNAMIC: "dynamic", TURN: "turn", FREE_FALL: "free-fall"}
TRIAD_KINDS = ("gyr", "acc", "mag")


class ProblemError(ValueError):
    """The board data cannot be calibrated as given; the message says what is missing."""


@dataclass
class TriadProblem:
    """One triad kind of all N sensors of a board, with its weak learners.

    triad: 'gyr' (rad/s), 'acc' (m/s²) or 'mag' (µT). raw [N, T, 3]: raw readings in the triad's unit.
    full_scale: the part's full-scale reading (triad unit); the net sees raw / full_scale.
    dt_s: sample period (s). labels [T] int: STATIC / DYNAMIC / TURN / FREE_FALL per sample.
    weak_S_inv [N, K, 3, 3], weak_b [N, K, 3]: the K weak linear learners x = S⁻¹ (y − b) per sensor.
    reference: the magnitude the constraints are scaled by and anchored to — 1 rad/s for the gyro
    (scale only), g (m/s²) for the accelerometer at rest, the local field norm (µT) for the magnetometer.
    turns: [(start, stop, angle)] level-turn spans (fractional sample positions) and the angle turned over
    each (2π × whole turns, rad): the gyroscope's anchor (eq. 3.5).
    pairs: [((a0, a1), (b0, b1))] averaging windows of consecutive stable positions (accelerometer, eq. 3.7).
    R_world_from_sensor [N, T, 3, 3]: each sensor's orientation integrated from its calibrated gyroscope
    (any fixed start); needed for 'acc' (eq. 3.7) and 'mag' (eq. 3.10), None for 'gyr'.
    """

    triad: str
    raw: np.ndarray
    full_scale: float
    dt_s: float
    labels: np.ndarray
    weak_S_inv: np.ndarray
    weak_b: np.ndarray
    reference: float = 1.0
    turns: list[tuple[float, float, float]] = field(default_factory=list)
    pairs: list[tuple[tuple[int, int], tuple[int, int]]] = field(default_factory=list)
    R_world_from_sensor: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.triad not in TRIAD_KINDS:
            raise ProblemError(f"two-tier: triad must be one of {TRIAD_KINDS}, not {self.triad!r}")
        self.raw = np.asarray(self.raw, dtype=float)
        n, t = self.raw.shape[:2]
        if self.raw.shape != (n, t, 3):
            raise ProblemError(f"two-tier: raw must be [N, T, 3], got {self.raw.shape}")
        self.labels = np.asarray(self.labels, dtype=np.int64)
        if self.labels.shape != (t,):
            raise ProblemError(f"two-tier: labels must be [T] = [{t}], got {self.labels.shape}")
        if self.weak_S_inv.shape[0] != n or self.weak_S_inv.shape[-2:] != (3, 3) or self.weak_b.shape[-1] != 3:
            raise ProblemError("two-tier: weak learners must be S_inv [N, K, 3, 3] and b [N, K, 3]")
        needs_rotation = self.triad in ("acc", "mag")
        if needs_rotation and self.R_world_from_sensor is None:
            raise ProblemError(f"two-tier: the {self.triad} constraints need the gyro-integrated orientation")
        if self.triad == "gyr" and not self.turns:
            raise ProblemError("two-tier: the gyroscope needs at least one full level turn (protocol #1)")
        if self.triad == "acc" and not self.pairs:
            raise ProblemError("two-tier: the accelerometer needs two consecutive stable positions (protocol #3)")

    @property
    def n_sensors(self) -> int:
        return self.raw.shape[0]

    @property
    def n_learners(self) -> int:
        return self.weak_S_inv.shape[1]

    def weak_mean(self) -> tuple[np.ndarray, np.ndarray]:
        """The weak ensemble as one linear model: mean S⁻¹ [N, 3, 3] and mean offset b [N, 3] (triad unit)."""
        S_inv = self.weak_S_inv.mean(axis=1)
        offset = np.einsum("nkij,nkj->ni", self.weak_S_inv, self.weak_b) / self.n_learners
        return S_inv, np.linalg.solve(S_inv, offset[..., None])[..., 0]


def windows(n_samples: int, length: int, min_length: int) -> np.ndarray:
    """Start/stop [W, 2] of consecutive windows of ``length`` samples; a last one shorter than
    ``min_length`` is dropped (§3.7.6: subsequences of 100, those ≤ 90 discarded)."""
    starts = np.arange(0, n_samples, length)
    stops = np.minimum(starts + length, n_samples)
    keep = stops - starts >= min_length
    return np.stack([starts[keep], stops[keep]], axis=1)


def split_windows(win: np.ndarray, seed: int, fractions=(0.7, 0.2, 0.1)) -> tuple[np.ndarray, ...]:
    """Random train/validation/test split of windows [W, 2] in the §3.7.6 ratio 70/20/10."""
    order = np.random.default_rng(seed).permutation(len(win))
    n_train = int(round(fractions[0] * len(win)))
    n_val = int(round(fractions[1] * len(win)))
    return win[order[:n_train]], win[order[n_train : n_train + n_val]], win[order[n_train + n_val :]]


def chunks(start: int, stop: int, length: int) -> np.ndarray:
    """[C, 2] consecutive pieces of at most ``length`` samples covering [start, stop) exactly."""
    s = np.arange(start, stop, length)
    return np.stack([s, np.minimum(s + length, stop)], axis=1)


def span_weights(start: float, stop: float) -> tuple[int, np.ndarray]:
    """Integration weights of the linearly interpolated samples over [start, stop] (fractional sample
    positions): ∫ x ds = Σ_j w_j x[first + j] (in samples; × dt for seconds). Returns (first, w)."""
    first, last = int(np.floor(start)), int(np.ceil(stop))
    w = np.zeros(last - first + 1)
    for k in range(first, last):
        u, v = max(start, k) - k, min(stop, k + 1) - k
        if v > u:
            w[k - first] += (v - u) - 0.5 * (v * v - u * u)
            w[k + 1 - first] += 0.5 * (v * v - u * u)
    return first, w
