"""Joint-angle drift correction (thesis eq. 5.2, 5.8–5.10): per-segment earth heading offsets kept
right at every neutral pose.

Eq. 5.2 inserts R^{G1G2} between two sensors' earth frames; §5.5.2 splits it through the root's frame,
so each segment carries an offset R_offset = R^{G}_{Gi} (our ``q_world_from_earth``) that eq. 5.8
re-estimates whenever the body is back in the zero (I-) pose: there the segment must have its
reference orientation relative to the pelvis, so the offset is whatever makes it so.

Neutral pose (eq. 5.9–5.10). Per sensor a moving average of the normalised accelerometer (eq. 5.9 is
garbled in print; we read it as the recursive average ā_k = ((n−1)·ā_{k−1} + â_k)/n, an exponential
average with a time constant of n samples = ``window_s``) is compared to the I-pose reference ā_0
(gravity in the sensor frame in the I-pose, from the calibration): ‖ā_k − ā_0‖ < ε0 on every sensor
(eq. 5.10). Because a moving average can sit near ā_0 while the limb swings through it, we add that
the body must be still (our addition, "never while moving"): every sample â_k within
``max_deviation`` of the average ā_k and every sensor's angular rate below ``max_rate``, for ``hold_s``
without a break, after a warm-up of one window.

Correction (eq. 5.8). At a held neutral pose, per non-root segment, the heading (twist about world
up) of expected ⊗ current⁻¹ — expected = root segment ⊗ (reference root⁻¹ ⊗ reference segment) — is
the offset's error. The thesis resets when *a joint's* yaw exceeds ε1 and then resets everything;
we correct each segment on its own when its own error exceeds ε1, and leave errors above
``max_correction`` alone (a foot turned out or the head turned at rest is posture, not drift; the
accelerometer cannot see yaw). Only the heading is corrected: tilt is observable by every sensor's
accelerometer and is the fusion's job. At most one correction per sensor every ``min_interval_s``.
The root's offset is never changed (it defines the world).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.signal import lfilter

from imocap.core import rotations as rot
from imocap.core.anatomy import reference as ref
from imocap.core.anatomy.calibration import AnatomyCalibration

_NEVER = np.iinfo(np.int64).min // 4


@dataclass(frozen=True)
class DriftParams:
    """Neutral-pose detection and offset update (eq. 5.8–5.10); angles in rad."""

    enabled: bool = True  # False: offsets stay as calibrated
    window_s: float = 1.0  # s, averaging time constant n/rate of eq. 5.9
    eps0: float = 0.1  # unitless, largest ‖ā_k − ā_0‖ of eq. 5.10 (0.1 ≈ 5.7° between unit vectors)
    eps1: float = float(np.deg2rad(1.0))  # rad, heading errors below this are left alone
    max_correction: float = float(np.deg2rad(20.0))  # rad, heading errors above this are posture: not corrected
    max_deviation: float = 0.05  # unitless, largest ‖â_k − ā_k‖ (≈ 2.9°): still, not swinging through neutral
    max_rate: float = 0.5  # rad/s, every sensor turning slower than this (still)
    hold_s: float = 0.5  # s, the conditions must hold this long before a correction
    min_interval_s: float = 2.0  # s, between two corrections of one sensor


@dataclass(frozen=True)
class DriftEvent:
    """One offset update: sensor, its segment, the heading correction (rad, counter-clockwise from above)
    applied to its earth frame, and when (hub time, ns)."""

    sensor: str
    segment: str
    angle_rad: float
    t_ns: int

    def to_dict(self) -> dict:
        return {"kind": "drift_correction", **self.__dict__}


@dataclass
class DriftState:
    """Per-subject drift-correction state (S sensors), saved and restored by the service.

    q_world_from_earth: [S, 4] current offsets; acc_avg: [S, 3] ā of eq. 5.9 (sensor frame, unit);
    n_seen: [S] samples averaged so far; q_prev: [S, 4] last orientation
    (rate); t_prev_ns: its time (None before the first frame); neutral_since_ns: start of the current
    neutral stretch (None when not neutral); last_update_ns: [S] last correction per sensor.
    """

    q_world_from_earth: np.ndarray
    acc_avg: np.ndarray
    n_seen: np.ndarray
    q_prev: np.ndarray
    t_prev_ns: int | None = None
    neutral_since_ns: int | None = None
    last_update_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @classmethod
    def initial(cls, calibration: AnatomyCalibration) -> DriftState:
        S = len(calibration.sensors)
        return cls(
            q_world_from_earth=np.array(calibration.q_world_from_earth, dtype=float),
            acc_avg=reference_acc(calibration),
            n_seen=np.zeros(S, dtype=np.int64),
            q_prev=rot.identity((S,)),
            last_update_ns=np.full(S, _NEVER, dtype=np.int64),
        )


def reference_acc(calibration: AnatomyCalibration) -> np.ndarray:
    """[S, 3] ā_0: unit gravity reaction (up) in each sensor frame in the I-pose (eq. 5.3)."""
    up_seg = rot.rotate(rot.conj(calibration.q_reference_segment), ref.UP_SMPL)
    return rot.rotate(rot.conj(calibration.q_segment_from_sensor), up_seg)


def _ffill(x: np.ndarray, ok: np.ndarray, first: np.ndarray) -> np.ndarray:
    """x [T, S, 3] with rows where ok [T, S] is False replaced by the last good row (``first`` [S, 3] before any)."""
    T = x.shape[0]
    idx = np.where(ok, np.arange(T)[:, None], -1)
    idx = np.maximum.accumulate(idx, axis=0)
    out = np.where((idx >= 0)[..., None], x[np.maximum(idx, 0), np.arange(x.shape[1])[None]], first[None])
    return out


def _ema(x: np.ndarray, alpha: float, y0: np.ndarray) -> np.ndarray:
    """y_k = (1−α)·y_{k−1} + α·x_k along axis 0, starting from y0 (shape of x[0])."""
    zi = ((1.0 - alpha) * y0)[None]
    y, _ = lfilter([alpha], [1.0, -(1.0 - alpha)], x, axis=0, zi=zi)
    return y


def neutral_heading_error(calibration: AnatomyCalibration, q_world_from_segment: np.ndarray) -> np.ndarray:
    """[..., S] rad, heading of expected ⊗ current⁻¹ per segment (0 for the root), eq. 5.8.

    q_world_from_segment: [..., S, 4]; expected = root ⊗ q_ref_root⁻¹ ⊗ q_ref_i (the I-pose seen from
    the root).
    """
    r = calibration.root_index
    q_ref = calibration.q_reference_segment
    rel = rot.mul(rot.conj(q_ref[r]), q_ref)  # [S, 4] q_root_from_segment in the I-pose
    expected = rot.mul(q_world_from_segment[..., r : r + 1, :], rel)
    err = ref.heading_of(rot.mul(expected, rot.conj(q_world_from_segment)))
    err[..., r] = 0.0
    return err


def drift_update(
    state: DriftState,
    params: DriftParams,
    calibration: AnatomyCalibration,
    t_ns: np.ndarray,
    q_world_from_sensor: np.ndarray,
    acc: np.ndarray | None = None,
    fresh: np.ndarray | None = None,
) -> tuple[DriftState, np.ndarray, np.ndarray, list[DriftEvent]]:
    """Run detection and correction over a block of frames on a common timeline.

    t_ns: [T] int64, increasing; q_world_from_sensor: [T, S, 4] fusion output (each sensor's earth
    frame); acc: [T, S, 3] m/s² or None (then the vertical of q stands in for the accelerometer);
    fresh: [T, S] bool, False where a sample is stale or missing (such frames are never neutral).
    Returns (new state, q_world_from_earth [T, S, 4] to use per frame, neutral [T] bool — the held
    neutral-pose detection —, events).
    """
    t = np.asarray(t_ns, dtype=np.int64)
    q = np.asarray(q_world_from_sensor, dtype=float)
    T, S = q.shape[:2]
    st = replace(state)
    offsets = np.broadcast_to(st.q_world_from_earth, (T, S, 4)).copy()
    if T == 0 or not params.enabled:
        return st, offsets, np.zeros(T, dtype=bool), []
    ok = np.all(np.isfinite(q), axis=-1)
    if fresh is not None:
        ok &= np.asarray(fresh, dtype=bool)
    if acc is None:
        x = rot.rotate(rot.conj(np.where(ok[..., None], q, rot.IDENTITY)), ref.UP_WORLD)
    else:
        a = np.asarray(acc, dtype=float)
        ok &= np.all(np.isfinite(a), axis=-1)
        x = a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-9)
    first = np.where((st.n_seen > 0)[:, None], st.acc_avg, np.where(ok[0][:, None], x[0], st.acc_avg))
    x = _ffill(x, ok, first)
    dt_s = np.diff(np.concatenate([[t[0] if st.t_prev_ns is None else st.t_prev_ns], t])).astype(float) * 1e-9
    rate_hz = 1.0 / max(float(np.median(dt_s[dt_s > 0])) if np.any(dt_s > 0) else 1.0 / 60.0, 1e-6)
    alpha = min(1.0, 1.0 / max(params.window_s * rate_hz, 1.0))
    y0 = np.where((st.n_seen > 0)[:, None], st.acc_avg, first)
    avg = _ema(x, alpha, y0)
    dev = np.linalg.norm(x - avg, axis=-1)
    # angular rate of every sensor between consecutive frames
    q_fill = np.where(ok[..., None], q, np.nan)
    prev = np.concatenate([st.q_prev[None] if st.t_prev_ns is not None else q_fill[:1], q_fill[:-1]])
    rate = rot.angle_between(np.nan_to_num(q_fill), np.nan_to_num(prev)) / np.maximum(dt_s, 1e-9)[:, None]
    rate = np.where(np.isfinite(q_fill[..., 0]) & np.isfinite(prev[..., 0]), rate, np.inf)
    if st.t_prev_ns is None:
        rate[0] = np.where(ok[0], 0.0, np.inf)
    n_seen = st.n_seen[None] + np.cumsum(ok, axis=0)
    warm = n_seen >= params.window_s * rate_hz
    a0 = reference_acc(calibration)
    near = np.linalg.norm(avg - a0[None], axis=-1) < params.eps0
    still = (dev < params.max_deviation) & (rate < params.max_rate)
    cond = np.all(ok & warm & near & still, axis=-1)  # [T]
    # held for hold_s: start time of the current run of cond, carried over from the state
    since = np.empty(T, dtype=np.int64)
    run_start = st.neutral_since_ns
    for k in range(T):  # cheap scalar loop over frames (no array work)
        if cond[k]:
            run_start = int(t[k]) if run_start is None else run_start
            since[k] = run_start
        else:
            run_start = None
            since[k] = np.iinfo(np.int64).max
    held = cond & (t - since >= int(params.hold_s * 1e9))
    events: list[DriftEvent] = []
    cand = np.flatnonzero(held)
    if cand.size:
        err_all = neutral_heading_error(calibration, calibration.apply(q[cand], offsets[cand]))  # [C, S]
        st.last_update_ns = correct_segments(
            calibration, params, t, q, offsets, cand, err_all, st.last_update_ns, events
        )
    st.q_world_from_earth = offsets[-1].copy()
    st.acc_avg = avg[-1].copy()
    st.n_seen = n_seen[-1].copy()
    st.q_prev = st.q_prev.copy()
    for s in range(S):
        good = np.flatnonzero(ok[:, s])
        if good.size:
            st.q_prev[s] = q[good[-1], s]
    st.t_prev_ns = int(t[-1])
    st.neutral_since_ns = None if not cond[-1] else int(since[-1])
    events.sort(key=lambda e: e.t_ns)
    return st, offsets, held, events


def correct_segments(
    calibration: AnatomyCalibration,
    params: DriftParams,
    t: np.ndarray,
    q: np.ndarray,
    offsets: np.ndarray,
    cand: np.ndarray,
    err_all: np.ndarray,
    last_update_ns: np.ndarray,
    events: list,
) -> np.ndarray:
    """Eq. 5.8 at the held neutral frames ``cand`` [C] of a block: t [T] ns, q [T, S, 4], err_all [C, S]
    rad (heading errors there with ``offsets``). Corrects ``offsets`` [T, S, 4] in place from each
    correction's frame on, appends a :class:`DriftEvent` per correction to ``events`` and returns the new
    last_update_ns [S]."""
    S = q.shape[1]
    r = calibration.root_index
    last_update_ns = last_update_ns.copy()
    min_gap = int(params.min_interval_s * 1e9)
    for s in range(S):
        if s == r:
            continue
        last = int(last_update_ns[s])
        err = err_all[:, s]
        k0 = 0
        while k0 < cand.size:
            elig = (t[cand[k0:]] - last >= min_gap) & (np.abs(err[k0:]) > params.eps1)
            elig &= np.abs(err[k0:]) <= params.max_correction
            hit = np.flatnonzero(elig)
            if hit.size == 0:
                break
            i = k0 + int(hit[0])
            j = int(cand[i])
            corr = float(err[i])
            offsets[j:, s] = rot.mul(ref.heading_rotation(corr), offsets[j, s])
            last = int(t[j])
            events.append(DriftEvent(calibration.sensors[s], calibration.segments[s], corr, int(t[j])))
            k0 = i + 1
            if k0 < cand.size:  # this segment's error on the later frames, with its new offset
                ks = cand[k0:]
                err = err.copy()
                err[k0:] = neutral_heading_error(calibration, calibration.apply(q[ks], offsets[ks]))[:, s]
        last_update_ns[s] = last
    return last_update_ns


def correct_drift(
    calibration: AnatomyCalibration,
    t_ns: np.ndarray,
    q_world_from_sensor: np.ndarray,
    acc: np.ndarray | None = None,
    params: DriftParams = DriftParams(),
) -> tuple[np.ndarray, np.ndarray, list[DriftEvent]]:
    """Batch drift correction of a whole recording from the calibration's offsets.

    t_ns [T]; q_world_from_sensor [T, S, 4]; acc [T, S, 3] m/s² or None. Returns (q_world_from_earth
    [T, S, 4], neutral [T] bool, events).
    """
    _, off, neutral, events = drift_update(
        DriftState.initial(calibration), params, calibration, t_ns, q_world_from_sensor, acc
    )
    return off, neutral, events
