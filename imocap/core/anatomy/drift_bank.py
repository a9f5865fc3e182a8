"""Drift correction (eq. 5.8–5.10) of many subjects in one vectorised step: the batched form of
:func:`imocap.core.anatomy.drift.drift_update`.

:func:`drift_update` is the readable reference and runs one subject's block of frames; here the
blocks of M subjects are padded to a common length G (``valid [M, G]``, padding only at the end) and
every step of the reference — accelerometer direction, forward fill, the average of eq. 5.9, the
stillness tests, eq. 5.10 and the hold time — runs once on ``[M, G, S]`` arrays. The correction itself
(eq. 5.8) is rare (only at a held neutral pose with an error above ε1, at most once per sensor every
``min_interval_s``): the heading errors of all held frames of all subjects are computed in one call, and
only a subject with an eligible error goes through the reference's
:func:`~imocap.core.anatomy.drift.correct_segments`. The results equal the reference's frame for frame
(tests/core/anatomy/test_anatomy_bank.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from imocap.core import rotations as rot
from imocap.core.anatomy import reference as ref
from imocap.core.anatomy.calibration import AnatomyCalibration
from imocap.core.anatomy.drift import DriftEvent, DriftParams, DriftState, correct_segments, reference_acc

_I64_MAX = np.iinfo(np.int64).max


@dataclass
class DriftBankState:
    """The :class:`~imocap.core.anatomy.drift.DriftState` of N subjects (S sensors each), one row per subject.

    q_world_from_earth [N, S, 4]; acc_avg [N, S, 3]; n_seen [N, S]; q_prev [N, S, 4]; t_prev_ns [N] with
    has_prev [N] (False: None); neutral_since_ns [N] with has_since [N]; last_update_ns [N, S].
    Per-subject constants from the calibration: q_segment_from_sensor [N, S, 4], q_reference_segment
    [N, S, 4], acc_ref [N, S, 3] (ā_0).
    """

    q_world_from_earth: np.ndarray
    acc_avg: np.ndarray
    n_seen: np.ndarray
    q_prev: np.ndarray
    t_prev_ns: np.ndarray
    has_prev: np.ndarray
    neutral_since_ns: np.ndarray
    has_since: np.ndarray
    last_update_ns: np.ndarray
    q_segment_from_sensor: np.ndarray
    q_reference_segment: np.ndarray
    acc_ref: np.ndarray

    @classmethod
    def empty(cls, n: int, S: int) -> DriftBankState:
        q = rot.identity((n, S))
        return cls(
            q.copy(),
            np.zeros((n, S, 3)),
            np.zeros((n, S), np.int64),
            q.copy(),
            np.zeros(n, np.int64),
            np.zeros(n, bool),
            np.zeros(n, np.int64),
            np.zeros(n, bool),
            np.zeros((n, S), np.int64),
            q.copy(),
            q.copy(),
            np.zeros((n, S, 3)),
        )

    def grow(self, n: int) -> None:
        """Room for n subjects (new rows zero)."""
        for name, a in self.__dict__.items():
            if a.shape[0] < n:
                b = np.zeros((n, *a.shape[1:]), a.dtype)
                b[: a.shape[0]] = a
                setattr(self, name, b)

    def set(self, i: int, calibration: AnatomyCalibration, state: DriftState | None = None) -> None:
        """Row i from a calibration and a state (None: the calibration's initial state)."""
        st = DriftState.initial(calibration) if state is None else state
        self.q_world_from_earth[i] = st.q_world_from_earth
        self.acc_avg[i] = st.acc_avg
        self.n_seen[i] = st.n_seen
        self.q_prev[i] = st.q_prev
        self.has_prev[i] = st.t_prev_ns is not None
        self.t_prev_ns[i] = 0 if st.t_prev_ns is None else st.t_prev_ns
        self.has_since[i] = st.neutral_since_ns is not None
        self.neutral_since_ns[i] = 0 if st.neutral_since_ns is None else st.neutral_since_ns
        self.last_update_ns[i] = st.last_update_ns
        self.q_segment_from_sensor[i] = calibration.q_segment_from_sensor
        self.q_reference_segment[i] = calibration.q_reference_segment
        self.acc_ref[i] = reference_acc(calibration)

    def get(self, i: int) -> DriftState:
        """Row i as a :class:`DriftState` (copies)."""
        return DriftState(
            q_world_from_earth=self.q_world_from_earth[i].copy(),
            acc_avg=self.acc_avg[i].copy(),
            n_seen=self.n_seen[i].copy(),
            q_prev=self.q_prev[i].copy(),
            t_prev_ns=int(self.t_prev_ns[i]) if self.has_prev[i] else None,
            neutral_since_ns=int(self.neutral_since_ns[i]) if self.has_since[i] else None,
            last_update_ns=self.last_update_ns[i].copy(),
        )


def _median_rate_hz(dt_s: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """[M] the reference's rate estimate 1 / median of the positive frame intervals (60 Hz without any)."""
    pos = (dt_s > 0) & valid
    lo = np.where(pos, dt_s, np.inf).min(axis=1)
    hi = np.where(pos, dt_s, -np.inf).max(axis=1)
    med = np.where(np.any(pos, axis=1), lo, 1.0 / 60.0)
    for m in np.flatnonzero(np.any(pos, axis=1) & (lo != hi)):  # uneven intervals (a time jump): rare
        med[m] = float(np.median(dt_s[m][pos[m]]))
    return 1.0 / np.maximum(med, 1e-6)


def heading_errors(q_reference_segment: np.ndarray, q_world_from_segment: np.ndarray, root_index: int) -> np.ndarray:
    """:func:`~imocap.core.anatomy.drift.neutral_heading_error` with a reference per row:
    q_reference_segment [C, S, 4], q_world_from_segment [C, S, 4] → [C, S] rad."""
    r = root_index
    rel = rot.mul(rot.conj(q_reference_segment[:, r : r + 1]), q_reference_segment)
    expected = rot.mul(q_world_from_segment[..., r : r + 1, :], rel)
    err = ref.heading_of(rot.mul(expected, rot.conj(q_world_from_segment)))
    err[..., r] = 0.0
    return err


def drift_update_bank(
    state: DriftBankState,
    rows: np.ndarray,
    params: DriftParams,
    calibrations: list[AnatomyCalibration],
    t_ns: np.ndarray,
    valid: np.ndarray,
    q_world_from_sensor: np.ndarray,
    acc: np.ndarray,
    have_acc: np.ndarray,
    fresh: np.ndarray,
) -> tuple[np.ndarray, list[list[DriftEvent]]]:
    """:func:`~imocap.core.anatomy.drift.drift_update` for the subjects ``rows`` [M] of ``state`` at once.

    t_ns [M, G] int64 (each row increasing); valid [M, G] bool (frames of row m: the first G_m ≥ 1);
    q_world_from_sensor [M, G, S, 4]; acc [M, G, S, 3] m/s² (used where have_acc [M]: the reference's
    ``acc`` of None otherwise); fresh [M, G, S] bool; calibrations: [M] the subjects' calibrations
    (for a correction). Updates the rows of ``state`` in place; returns (q_world_from_earth [M, G, S, 4]
    per frame, events per subject sorted by time).
    """
    t = np.asarray(t_ns, dtype=np.int64)
    q = q_world_from_sensor
    M, G, S = q.shape[:3]
    offsets = np.broadcast_to(state.q_world_from_earth[rows][:, None], (M, G, S, 4)).copy()
    events: list[list[DriftEvent]] = [[] for _ in range(M)]
    if M == 0 or not params.enabled:
        return offsets, events
    has_prev = state.has_prev[rows]
    n_seen0 = state.n_seen[rows]
    acc_avg0 = state.acc_avg[rows]
    ok = np.all(np.isfinite(q), axis=-1) & fresh & valid[..., None]
    x_up = rot.rotate(rot.conj(np.where(ok[..., None], q, rot.IDENTITY)), ref.UP_WORLD)
    if np.any(have_acc):
        ok_acc = ok & np.all(np.isfinite(acc), axis=-1)
        x_acc = acc / np.maximum(np.linalg.norm(acc, axis=-1, keepdims=True), 1e-9)
        sel = have_acc[:, None, None]
        ok = np.where(sel, ok_acc, ok)
        x = np.where(sel[..., None], x_acc, x_up)
    else:
        x = x_up
    seen = (n_seen0 > 0)[..., None]
    first = np.where(seen, acc_avg0, np.where(ok[:, 0, :, None], x[:, 0], acc_avg0))
    # forward fill along the frames (the reference's _ffill)
    idx = np.maximum.accumulate(np.where(ok, np.arange(G)[None, :, None], -1), axis=1)
    x = np.where(
        (idx >= 0)[..., None],
        x[np.arange(M)[:, None, None], np.maximum(idx, 0), np.arange(S)[None, None]],
        first[:, None],
    )
    t0 = np.where(has_prev, state.t_prev_ns[rows], t[:, 0])
    dt_s = np.diff(np.concatenate([t0[:, None], t], axis=1), axis=1).astype(float) * 1e-9
    rate_hz = _median_rate_hz(dt_s, valid)
    alpha = np.minimum(1.0, 1.0 / np.maximum(params.window_s * rate_hz, 1.0))[:, None, None]
    # the average of eq. 5.9: y_k = (1 − α)·y_{k−1} + α·x_k (the reference's lfilter, same operations)
    y = np.where(seen, acc_avg0, first)
    avg = np.empty_like(x)
    for k in range(G):
        y = (1.0 - alpha) * y + alpha * x[:, k]
        avg[:, k] = y
    dev = np.linalg.norm(x - avg, axis=-1)
    q_fill = np.where(ok[..., None], q, np.nan)
    prev0 = np.where(has_prev[:, None, None], state.q_prev[rows], q_fill[:, 0])
    prev = np.concatenate([prev0[:, None], q_fill[:, :-1]], axis=1)
    rate = rot.angle_between(np.nan_to_num(q_fill), np.nan_to_num(prev)) / np.maximum(dt_s, 1e-9)[..., None]
    rate = np.where(np.isfinite(q_fill[..., 0]) & np.isfinite(prev[..., 0]), rate, np.inf)
    rate[:, 0] = np.where(has_prev[:, None], rate[:, 0], np.where(ok[:, 0], 0.0, np.inf))
    n_seen = n_seen0[:, None] + np.cumsum(ok, axis=1)
    warm = n_seen >= (params.window_s * rate_hz)[:, None, None]
    near = np.linalg.norm(avg - state.acc_ref[rows][:, None], axis=-1) < params.eps0
    still = (dev < params.max_deviation) & (rate < params.max_rate)
    cond = np.all(ok & warm & near & still, axis=-1)  # [M, G]
    since = np.empty((M, G), dtype=np.int64)
    run_on = state.has_since[rows].copy()
    run = state.neutral_since_ns[rows].copy()
    for k in range(G):
        run = np.where(cond[:, k], np.where(run_on, run, t[:, k]), run)
        run_on = cond[:, k]
        since[:, k] = np.where(run_on, run, _I64_MAX)
    held = cond & (t - since >= int(params.hold_s * 1e9))
    last_update = state.last_update_ns[rows]
    if np.any(held):
        cm, ck = np.nonzero(held)
        r = calibrations[0].root_index
        qsfs = state.q_segment_from_sensor[rows][cm]
        seg = rot.mul(rot.mul(offsets[cm, ck], q[cm, ck]), rot.conj(qsfs))
        err = heading_errors(state.q_reference_segment[rows][cm], seg, r)  # [C, S]
        gap = t[cm, ck][:, None] - last_update[cm] >= int(params.min_interval_s * 1e9)
        elig = gap & (np.abs(err) > params.eps1) & (np.abs(err) <= params.max_correction)
        elig[:, r] = False
        for m in np.unique(cm[np.any(elig, axis=1)]):
            cal = calibrations[m]
            n = int(valid[m].sum())
            these = cm == m
            off_m = offsets[m, :n]
            last_update[m] = correct_segments(
                cal, params, t[m, :n], q[m, :n], off_m, ck[these], err[these], last_update[m], events[m]
            )
            offsets[m, n:] = off_m[-1]
            events[m].sort(key=lambda e: e.t_ns)
    last = valid.sum(axis=1) - 1
    ar = np.arange(M)
    state.q_world_from_earth[rows] = offsets[ar, last]
    state.acc_avg[rows] = avg[ar, last]
    state.n_seen[rows] = n_seen[ar, last]
    good = np.max(np.where(ok, np.arange(G)[None, :, None], -1), axis=1)  # [M, S] last good frame
    q_prev = state.q_prev[rows]
    state.q_prev[rows] = np.where((good >= 0)[..., None], q[ar[:, None], np.maximum(good, 0), np.arange(S)], q_prev)
    state.t_prev_ns[rows] = t[ar, last]
    state.has_prev[rows] = True
    state.has_since[rows] = cond[ar, last]
    state.neutral_since_ns[rows] = np.where(cond[ar, last], since[ar, last], 0)
    state.last_update_ns[rows] = last_update
    return offsets, events
