"""Resampling a motion to another frame rate, with an anti-alias low-pass filter.

The 120 Hz captures carry marker jitter up to their Nyquist frequency; subsampling them to 60 Hz
would fold everything above 30 Hz back into the band, and differentiating them (for synthetic
accelerometers) would amplify it. Downsampling therefore low-passes first, then samples.

Filter: a linear-phase (zero-delay) FIR low-pass, Kaiser-window design (scipy ``firwin``), with
its −6 dB point at ``cutoff_ratio`` × output rate (24 Hz for 60 Hz), a transition band of
``transition_ratio`` × output rate (18–30 Hz: the stop band starts at the output Nyquist) and
``attenuation_db`` of stop-band attenuation (60 dB). Passband ripple is below 0.1 %, so slow
motion passes unchanged.

Rotations are filtered in a locally linearised space: for each frame c, the neighbours within the
filter window are expressed as exp-maps relative to frame c, ``r_k = log(q_c⁻¹ q_{c+k})``, the
filter is applied to those vectors, and the result is mapped back, ``q_c ⊗ exp(Σ h_k r_k)``. For
a rotation about a fixed axis this is exactly the linear filter of the angle; in general it is
the tangent-space (first-order) filter, accurate while the window spans less than ~180° of motion
(0.15 s at 120 Hz: a 1200°/s spin). Positions are filtered directly. Ends are padded by point
reflection (positions ``2x₀ − x_k``, rotations ``q₀ q_k⁻¹ q₀``), which keeps a constant velocity
at the ends unbiased. Output frames are then taken at ``n / rate_out`` s: by slerp / linear
interpolation between the two nearest filtered input frames (exact frames for integer ratios).
Upsampling only interpolates.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy import ndimage, signal

from imocap.core import rotations as rot
from imocap.core.body.motion import Motion
from imocap.core.mocap.continuity import continuous_quats, continuous_rotvec


@dataclass(frozen=True)
class ResampleParams:
    """Anti-alias filter of :func:`resample_motion`.

    cutoff_ratio: −6 dB frequency as a fraction of the output rate (0.4 → 24 Hz at 60 Hz);
    transition_ratio: width of the transition band, fraction of the output rate (0.2 → 18–30 Hz);
    attenuation_db: stop-band attenuation (dB); more costs taps (≈ 37 at 120 → 60 Hz).
    """

    cutoff_ratio: float = 0.4
    transition_ratio: float = 0.2
    attenuation_db: float = 60.0


def lowpass_taps(rate_in: float, rate_out: float, params: ResampleParams = ResampleParams()) -> np.ndarray:
    """[K] FIR taps (odd K, symmetric, sum 1) of the anti-alias filter for rate_in → rate_out (Hz)."""
    nyq = 0.5 * rate_in
    cutoff = params.cutoff_ratio * rate_out
    width = params.transition_ratio * rate_out
    if cutoff + 0.5 * width >= nyq:
        raise ValueError(
            f"anti-alias filter up to {cutoff + 0.5 * width:.1f} Hz does not fit below the input Nyquist {nyq:.1f} Hz; "
            "lower cutoff_ratio/transition_ratio or do not filter (rate_out ≥ rate_in)"
        )
    n, beta = signal.kaiserord(params.attenuation_db, width / nyq)
    n |= 1  # odd: symmetric about a centre tap, zero delay
    taps = signal.firwin(n, cutoff / nyq, window=("kaiser", beta))
    return taps / taps.sum()


def filter_positions(x: np.ndarray, taps: np.ndarray) -> np.ndarray:
    """Zero-phase FIR of [T, ...] samples along axis 0, point-reflected ends. Returns [T, ...]."""
    x = np.asarray(x, dtype=float)
    M = len(taps) // 2
    T = x.shape[0]
    if T < 2 or M == 0:
        return x.copy()
    lo = np.clip(np.arange(M, 0, -1), 0, T - 1)
    hi = np.clip(np.arange(T - 2, T - 2 - M, -1), 0, T - 1)
    ext = np.concatenate([2 * x[:1] - x[lo], x, 2 * x[-1:] - x[hi]], axis=0)
    y = ndimage.correlate1d(ext, taps, axis=0, mode="nearest")
    return y[M : M + T]


def filter_rotations(q: np.ndarray, taps: np.ndarray, centers: np.ndarray | None = None) -> np.ndarray:
    """Tangent-space FIR of rotations [T, ..., 4] along axis 0 (see module docstring).

    centers: frame indices [N] at which to evaluate the filter (None: every frame). Returns
    [N, ..., 4] (or [T, ..., 4]).
    """
    q = continuous_quats(rot.normalize(q))
    M = len(taps) // 2
    T = q.shape[0]
    c = np.arange(T) if centers is None else np.asarray(centers, dtype=int)
    if T < 2 or M == 0:
        return q[c].copy()
    lo = np.clip(np.arange(M, 0, -1), 0, T - 1)
    hi = np.clip(np.arange(T - 2, T - 2 - M, -1), 0, T - 1)
    before = rot.mul(rot.mul(q[:1], rot.conj(q[lo])), q[:1])
    after = rot.mul(rot.mul(q[-1:], rot.conj(q[hi])), q[-1:])
    ext = np.concatenate([before, q, after], axis=0)
    qc = q[c]
    qc_inv = rot.conj(qc)
    acc = np.zeros(qc.shape[:-1] + (3,))
    for k, h in enumerate(taps):
        acc += h * rot.as_rotvec(rot.mul(qc_inv, ext[c + k]))
    return rot.normalize(rot.mul(qc, rot.from_rotvec(acc)))


def output_frame_positions(n_in: int, rate_in: float, rate_out: float) -> np.ndarray:
    """[N] fractional input-frame index of each output frame ``n / rate_out`` s within the input's span."""
    duration = (n_in - 1) / rate_in
    n_out = int(np.floor(duration * rate_out + 1e-9)) + 1
    return np.arange(n_out) * (rate_in / rate_out)


def sample_rotations(q: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Rotations [T, ..., 4] at fractional frames u [N] (slerp between neighbours). Returns [N, ..., 4]."""
    i0 = np.clip(np.floor(u + 1e-9).astype(int), 0, q.shape[0] - 1)
    i1 = np.minimum(i0 + 1, q.shape[0] - 1)
    f = np.clip(u - i0, 0.0, 1.0).reshape((-1,) + (1,) * (q.ndim - 2))
    exact = np.all(f < 1e-9)
    return q[i0].copy() if exact else rot.slerp(q[i0], q[i1], np.broadcast_to(f, q[i0].shape[:-1]))


def sample_positions(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Samples [T, ...] at fractional frames u [N] (linear interpolation). Returns [N, ...]."""
    i0 = np.clip(np.floor(u + 1e-9).astype(int), 0, x.shape[0] - 1)
    i1 = np.minimum(i0 + 1, x.shape[0] - 1)
    f = np.clip(u - i0, 0.0, 1.0).reshape((-1,) + (1,) * (x.ndim - 1))
    return x[i0] * (1 - f) + x[i1] * f


def resample_motion(motion: Motion, rate_hz: float, params: ResampleParams = ResampleParams()) -> Motion:
    """The motion at ``rate_hz`` (Hz): low-passed when downsampling, then sampled at n / rate_hz s.

    Joint rotations are filtered on the rotation group (module docstring), the root position
    linearly. Offsets, source and licence are kept; ``meta["source_rate_hz"]`` records the input rate.
    """
    if rate_hz <= 0:
        raise ValueError(f"rate_hz must be positive, got {rate_hz}")
    meta = {**motion.meta, "source_rate_hz": motion.meta.get("source_rate_hz", motion.rate_hz)}
    if abs(rate_hz - motion.rate_hz) < 1e-9 * rate_hz:
        return replace(motion, meta=meta)
    q = motion.joint_quats()
    pos = motion.root_pos
    u = output_frame_positions(motion.n_frames, motion.rate_hz, rate_hz)
    if rate_hz < motion.rate_hz:
        taps = lowpass_taps(motion.rate_hz, rate_hz, params)
        # Filter rotations only at the input frames the output samples from (half the work at 2:1).
        i0 = np.clip(np.floor(u + 1e-9).astype(int), 0, motion.n_frames - 1)
        exact = np.all(np.abs(u - i0) < 1e-9)  # then sample_rotations reads q[i0] only
        need = np.unique(i0 if exact else np.concatenate([i0, np.minimum(i0 + 1, motion.n_frames - 1)]))
        filtered = filter_rotations(q, taps, need)
        q = rot.identity(q.shape[:-1])
        q[need] = filtered
        pos = filter_positions(pos, taps)
    else:
        q = continuous_quats(q)
    return replace(
        motion,
        rate_hz=float(rate_hz),
        joint_rotvec=continuous_rotvec(sample_rotations(q, u)),
        root_pos=sample_positions(pos, u),
        meta=meta,
    )
