"""Sliding-window pose inference for many subjects (thesis §7.5.6, Fig. 7.4b), and offline chunks.

Online. Each subject's segment frames become model inputs as they arrive. Frame k is **final**
once the ``future`` frames after it have arrived; it is then predicted from a window that holds
at least ``past`` frames up to and including k (fewer at the start: the WARMING_UP flag) and at
least ``future`` frames after it. A subject is **due** when ``hop`` of its frames are final and not
yet emitted; :meth:`OnlineScheduler.step` runs every due subject in ONE model call (B = subjects ×
M rows, M MC-dropout samples per window) and returns, per subject, exactly the frames that became
final — each input frame gets exactly one output frame. The window of a call covers the ``hop``
frames it emits plus ``past - 1`` frames before them and ``future`` after, so its length is
``past + future + hop - 1`` (160 for the default 130/30 and hop 1: the thesis' window).

Two engines. The **window** engine recomputes the whole window per hop in both directions (the thesis'
way; nothing of the previous call is reused). The **streaming** engine (an
:class:`~imocap.core.pose.uncertainty.McStream`: the model split into its directions, imocap/train/stream.py)
carries each subject's forward-LSTM state between calls and runs per call only the ``hop`` emitted frames
and the ``future`` look-ahead: frame k then sees every frame before it (not just ``past - 1``), and ``past``
only decides the WARMING_UP flag. It is 4.7× cheaper at hop 5 at equal accuracy (docs/benchmarks.md, Pose
serving speed). Subjects whose calls differ in shape (one still warming up, or flushed) are run in one call
per shape, so that a batched result equals the one-at-a-time result; in steady state there is one call.

Stale sensors: a frame whose input sensors (the five end segments and the pelvis) include a stale
one — flagged by the sender, or a non-finite / zero quaternion, which is replaced by that sensor's
last good orientation — is predicted as usual and flagged SENSOR_MISSING.

Offline (:func:`offline_estimate`): the whole sequence bidirectionally, cut into chunks with
context on both sides, the chunks batched into as few calls as their lengths allow.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import IntFlag

import numpy as np

from imocap.core.body.sites import DEFAULT_SITES
from imocap.core.pose import features
from imocap.core.pose.uncertainty import (
    SIGMA_FLAG_RAD,
    McEstimate,
    McStream,
    StreamState,
    joint_bits,
    uncertain_joints,
)

#: estimate(x [N, T, 30], keep) → McEstimate of [N, T_keep, 45]: the window positions ``keep`` (a slice)
Estimator = Callable[[np.ndarray, slice], McEstimate]


class PoseFlag(IntFlag):
    """Bits of PoseFrame.flags (the same values as proto/imocap/pose.proto's PoseFlag)."""

    NONE = 0
    SENSOR_MISSING = 1  # at least one input sensor stale at this frame
    WARMING_UP = 2  # the window is not full: fewer than `past` frames before, or fewer than `future` after (flush)
    LIMIT_VIOLATION = 4  # a joint-limit discriminator flagged the pose
    UNCERTAIN = 8  # at least one joint's total σ exceeds the threshold (PoseFrame.uncertain_joints says which)


_SENSOR_OF_SEGMENT = {s.segment: s.name for s in DEFAULT_SITES}


def sensor_names(segments, sensors=()) -> list[str]:
    """The sensor name of each of K segments: ``sensors`` when given (SegmentFrames.sensors), else the
    default site's sensor of each segment name (``left_elbow`` → ``left_wrist``)."""
    if len(sensors):
        return [str(s) for s in sensors]
    return [_SENSOR_OF_SEGMENT.get(str(s), str(s)) for s in segments]


@dataclass(frozen=True)
class WindowParams:
    past: int = 130  # frames at or before the output frame, itself included
    future: int = 30  # frames after the output frame (the latency: future / rate_hz)
    hop: int = 1  # frames emitted per call and subject
    samples: int = 8  # M, MC-dropout passes per window (1: deterministic, σ_e = 0)
    sigma_flag_rad: float = SIGMA_FLAG_RAD

    def __post_init__(self) -> None:
        if self.past < 1 or self.future < 0 or self.hop < 1 or self.samples < 1:
            raise ValueError(
                f"window needs past ≥ 1, future ≥ 0, hop ≥ 1, samples ≥ 1 (got {self.past}/{self.future}, "
                f"hop {self.hop}, samples {self.samples})"
            )

    @property
    def window(self) -> int:
        """Frames in a full window of one call."""
        return self.past + self.future + self.hop - 1


@dataclass
class PoseFrames:
    """n output frames of one subject. Arrays [n, ...]; σ and μ over the model's 45 outputs (rad)."""

    subject: str
    t_ns: np.ndarray  # int64 [n], the input frames' times
    mu: np.ndarray  # [n, 45] rad
    sigma_aleatoric: np.ndarray  # [n, 45] rad
    sigma_epistemic: np.ndarray  # [n, 45] rad
    q_world_from_root: np.ndarray  # [n, 4], pelvis segment (joint 0)
    root_sigma: np.ndarray  # [n] rad, the pelvis segment's σ (σ of joint 0, aleatoric)
    flags: np.ndarray  # uint32 [n], PoseFlag bits
    rx_ns: np.ndarray  # int64 [n], receive time of the newest input frame the prediction used
    index: np.ndarray  # int64 [n], frame number in the subject's stream (0 = its first frame)
    sigma_flag_rad: float = SIGMA_FLAG_RAD

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])

    def joint_rotvec(self) -> np.ndarray:
        """[n, 24, 3] rad, SMPL exp-maps, joint 0 from the pelvis segment."""
        return features.joint_rotvec(self.mu, self.q_world_from_root)

    def sigmas(self) -> tuple[np.ndarray, np.ndarray]:
        """(σ_aleatoric, σ_epistemic) [n, 24, 3] rad; identity joints 0, the root's aleatoric σ = the pelvis σ."""
        sa = features.joint_rotvec(self.sigma_aleatoric)
        se = features.joint_rotvec(self.sigma_epistemic)
        sa[:, 0, :] = self.root_sigma[:, None]
        return sa, se

    def uncertain(self) -> np.ndarray:
        """uint32 [n]: bit j set where joint j's total σ exceeds ``sigma_flag_rad`` in some component."""
        sa, se = self.sigmas()
        return joint_bits(uncertain_joints(np.sqrt(sa**2 + se**2), self.sigma_flag_rad))

    def all_flags(self) -> np.ndarray:
        """uint32 [n]: ``flags`` with UNCERTAIN set where any joint is uncertain."""
        return self.flags | np.where(self.uncertain() != 0, np.uint32(PoseFlag.UNCERTAIN), np.uint32(0))

    @staticmethod
    def concat(parts: list[PoseFrames]) -> PoseFrames:
        p0 = parts[0]
        if len(parts) == 1:
            return p0
        cat = {
            f: np.concatenate([getattr(p, f) for p in parts])
            for f in ("t_ns", "mu", "sigma_aleatoric", "sigma_epistemic", "q_world_from_root", "root_sigma")
        }
        cat.update({f: np.concatenate([getattr(p, f) for p in parts]) for f in ("flags", "rx_ns", "index")})
        return PoseFrames(subject=p0.subject, sigma_flag_rad=p0.sigma_flag_rad, **cat)


class SegmentInput:
    """One subject's segment frames → model inputs. ``clean`` runs per message (cheap: picks the six
    sensors, repairs broken quaternions); ``features`` converts many frames at once, and successive
    calls give the same inputs as one call on the whole sequence (the 3param_rate rates included)."""

    ORDER = (*features.INPUT_SENSORS, features.ROOT_SENSOR)

    def __init__(self, kind: str, rate_hz: float) -> None:
        self.kind = kind
        self.rate_hz = float(rate_hz)
        self._last_good: np.ndarray | None = None  # [6, 4] last good q (repairs)
        self._last_conv: np.ndarray | None = None  # [6, 4] last converted q (rates)

    def clean(self, q_world_from_segment, sensors, stale=None, sigma=None):
        """(q6 [T, 6, 4] of the five end segments and the pelvis, missing bool [T], root_sigma [T] rad).

        sensors: [K] names of q's [T, K, 4]; stale: bool [T, K] or None; sigma: [T, K] rad or None. A
        non-finite or zero quaternion is replaced by that sensor's last good one and counts as stale.
        Raises features.FeatureError if one of the six sensors is absent."""
        idx, root = features.sensor_order(sensors)
        cols = [*idx, root]
        q = np.array(np.asarray(q_world_from_segment, dtype=float)[:, cols, :])  # [T, 6, 4]
        T = q.shape[0]
        st = np.zeros((T, 6), bool) if stale is None else np.asarray(stale, bool)[:, cols].copy()
        bad = ~np.isfinite(q).all(axis=-1) | ~(np.linalg.norm(q, axis=-1) > 1e-6)
        if bad.any():
            last = self._last_good if self._last_good is not None else np.tile([1.0, 0.0, 0.0, 0.0], (6, 1))
            for t in range(T):
                q[t][bad[t]] = last[bad[t]]
                last = q[t]
            st |= bad
        if T:
            self._last_good = q[-1].copy()
        rs = np.zeros(T) if sigma is None else np.nan_to_num(np.asarray(sigma, float)[:, root], nan=0.0)
        return q, st.any(axis=1), rs

    def features(self, q6: np.ndarray) -> np.ndarray:
        """float32 [T, 30] model inputs of the next T cleaned frames q6 [T, 6, 4]."""
        if q6.shape[0] == 0:
            return np.zeros((0, features.N_INPUTS), np.float32)
        if self.kind == "3param_rate" and self._last_conv is not None:
            x = features.model_inputs(np.concatenate([self._last_conv[None], q6]), self.kind, self.ORDER, self.rate_hz)
            x = x[1:]
        else:
            x = features.model_inputs(q6, self.kind, self.ORDER, self.rate_hz)
        self._last_conv = q6[-1].copy()
        return x

    def convert(self, q_world_from_segment, sensors, stale=None, sigma=None):
        """clean + features: (x float32 [T, 30], q_root [T, 4], missing bool [T], root_sigma [T])."""
        q6, missing, rs = self.clean(q_world_from_segment, sensors, stale, sigma)
        return self.features(q6), q6[:, 5, :], missing, rs


@dataclass
class _Stream:
    """One subject's buffered frames; buffer row 0 is stream frame ``base``. Inputs x exist for the
    first ``n_conv`` frames (converted lazily, many frames per call)."""

    conv: SegmentInput
    q6: np.ndarray  # [N, 6, 4] cleaned segment orientations
    x: np.ndarray  # [n_conv - base, 30]
    t_ns: np.ndarray
    root_sigma: np.ndarray
    missing: np.ndarray
    rx_ns: np.ndarray
    base: int = 0
    n_in: int = 0  # frames received
    n_conv: int = 0  # frames converted to model inputs
    n_final: int = 0  # frames emitted
    last_push: float = field(default_factory=time.monotonic)
    state: StreamState | None = None  # streaming engine: the carried forward-LSTM state (McStream)


@dataclass(frozen=True)
class _Call:
    """One subject's part of a model call: emit stream frames k0 … k0 + n_emit - 1; the input ends at
    ``stop`` (exclusive) and, in the window engine, starts at ``start``."""

    subject: str
    start: int
    k0: int
    n_emit: int
    stop: int

    def shape(self, streaming: bool) -> tuple[int, ...]:
        """Members of one call must agree on this: (h, F) streaming, (length, offset, h) windowed."""
        if streaming:
            return (self.n_emit, self.stop - self.k0 - self.n_emit)
        return (self.stop - self.start, self.k0 - self.start, self.n_emit)


class OnlineScheduler:
    """Sliding-window inference for many subjects; see the module docstring.

    estimate: the engine. An :class:`~imocap.core.pose.uncertainty.McStream` (``model.streamer(M)``) runs the
    streaming graph, carrying each subject's forward state; any other callable is the window engine,
    estimate(x [N, T, 30], keep: slice) → McEstimate [N, T_keep, 45] of the window positions ``keep``,
    one model call (e.g. ``lambda x, keep: mc_dropout(model.mc_run, x, params.samples, keep)``);
    kind and rate_hz: the model's.
    """

    def __init__(
        self, estimate: Estimator | McStream, params: WindowParams = WindowParams(), *, kind="6param", rate_hz=60.0
    ):
        self.estimate = estimate
        self.streaming = isinstance(estimate, McStream)
        self.params = params
        self.kind = kind
        self.rate_hz = float(rate_hz)
        self._streams: dict[str, _Stream] = {}
        self.calls = 0  # model calls made
        self.rows = 0  # windows run (subjects × calls, before × M)
        self.model_s = 0.0  # wall time inside estimate()

    @property
    def subjects(self) -> list[str]:
        return list(self._streams)

    def pending(self, subject: str) -> int:
        """Frames of ``subject`` received and not emitted yet."""
        s = self._streams[subject]
        return s.n_in - s.n_final

    def idle_s(self, subject: str) -> float:
        """Seconds since ``subject``'s last push."""
        return time.monotonic() - self._streams[subject].last_push

    def push(self, subject: str, t_ns, q_world_from_segment, sensors, stale=None, sigma=None, rx_ns=0) -> int:
        """Add T frames of ``subject`` (q [T, K, 4] of the sensors named ``sensors``; stale bool [T, K];
        sigma [T, K] rad; rx_ns: receive wall time, int or [T]). Returns T. Raises
        features.FeatureError when an input sensor is absent (nothing is added then)."""
        s = self._streams.get(subject)
        if s is None:
            s = self._new_stream()
        q6, missing, rs = s.conv.clean(q_world_from_segment, sensors, stale, sigma)
        self._streams.setdefault(subject, s)
        T = q6.shape[0]
        t = np.asarray(t_ns, dtype=np.int64).reshape(T)
        rx = np.broadcast_to(np.asarray(rx_ns, dtype=np.int64), (T,))
        s.q6 = np.concatenate([s.q6, q6])
        s.t_ns = np.concatenate([s.t_ns, t])
        s.root_sigma = np.concatenate([s.root_sigma, rs])
        s.missing = np.concatenate([s.missing, missing])
        s.rx_ns = np.concatenate([s.rx_ns, rx])
        s.n_in += T
        s.last_push = time.monotonic()
        return T

    def drop(self, subject: str) -> None:
        """Forget ``subject`` (its unemitted frames are lost: flush() first to emit them)."""
        self._streams.pop(subject, None)

    def _new_stream(self) -> _Stream:
        return _Stream(
            conv=SegmentInput(self.kind, self.rate_hz),
            q6=np.zeros((0, 6, 4)),
            x=np.zeros((0, features.N_INPUTS), np.float32),
            t_ns=np.zeros(0, np.int64),
            root_sigma=np.zeros(0),
            missing=np.zeros(0, bool),
            rx_ns=np.zeros(0, np.int64),
        )

    def due(self) -> list[str]:
        """Subjects with at least ``hop`` final frames not emitted yet."""
        p = self.params
        return [k for k, s in self._streams.items() if s.n_in - p.future - s.n_final >= p.hop]

    def step(self) -> dict[str, PoseFrames]:
        """Run every due subject (again while any is still due) and return the frames that became final."""
        out: dict[str, list[PoseFrames]] = {}
        while True:
            due = self.due()
            if not due:
                break
            jobs = [(k, self.params.hop, self.params.future) for k in due]
            for k, frames in self._run(jobs).items():
                out.setdefault(k, []).append(frames)
        return {k: PoseFrames.concat(v) for k, v in out.items()}

    def flush(self, subject: str) -> PoseFrames | None:
        """Emit every remaining frame of ``subject`` now (the last ones with fewer future frames than
        ``future``: flagged WARMING_UP); None if nothing is pending."""
        s = self._streams.get(subject)
        if s is None:
            return None
        p = self.params
        parts = []
        while s.n_in - p.future - s.n_final >= p.hop:
            parts.append(self._run([(subject, p.hop, p.future)])[subject])
        if s.n_in > s.n_final:
            parts.append(self._run([(subject, s.n_in - s.n_final, 0)])[subject])
        return PoseFrames.concat(parts) if parts else None

    # --- internals

    def _convert(self, subjects: list[str]) -> None:
        """Model inputs of every received frame of ``subjects``: one features call for all of them
        (per subject for 3param_rate, whose rates need each subject's previous frame)."""
        todo = [self._streams[k] for k in subjects if self._streams[k].n_conv < self._streams[k].n_in]
        if not todo:
            return
        parts = [s.q6[s.n_conv - s.base :] for s in todo]
        if self.kind == "3param_rate":
            xs = [s.conv.features(q) for s, q in zip(todo, parts, strict=True)]
        else:
            x_all = todo[0].conv.features(np.concatenate(parts))
            xs = np.split(x_all, np.cumsum([len(q) for q in parts])[:-1])
            for s, q in zip(todo, parts, strict=True):
                s.conv._last_conv = q[-1].copy()
        for s, x in zip(todo, xs, strict=True):
            s.x = np.concatenate([s.x, x])
            s.n_conv = s.n_in

    def _run(self, jobs: list[tuple[str, int, int]]) -> dict[str, PoseFrames]:
        """jobs: (subject, frames to emit, future frames required after them); one call per input shape."""
        p = self.params
        self._convert([k for k, _, _ in jobs])
        groups: dict[tuple[int, ...], list[_Call]] = {}
        for k, n_emit, fut in jobs:
            s = self._streams[k]
            k0 = s.n_final
            call = _Call(k, max(0, k0 - (p.past - 1)), k0, n_emit, min(k0 + n_emit + fut, s.n_in))
            groups.setdefault(call.shape(self.streaming), []).append(call)
        res: dict[str, PoseFrames] = {}
        for members in groups.values():
            t0 = time.perf_counter()
            est = self._stream_call(members) if self.streaming else self._window_call(members)
            self.model_s += time.perf_counter() - t0
            self.calls += 1
            self.rows += len(members)
            for i, c in enumerate(members):
                res[c.subject] = self._emit(c, est.mu[i], est.sigma_aleatoric[i], est.sigma_epistemic[i])
        return res

    def _window_call(self, members: list[_Call]) -> McEstimate:
        """Window engine: each member's whole window, recomputed (frames start … stop)."""
        xs = [self._rows(c.subject, c.start, c.stop) for c in members]
        a = members[0].k0 - members[0].start
        return self.estimate(np.stack(xs), slice(a, a + members[0].n_emit))

    def _stream_call(self, members: list[_Call]) -> McEstimate:
        """Streaming engine: the emitted frames and the look-ahead, from each member's carried state."""
        x_now = np.stack([self._rows(c.subject, c.k0, c.k0 + c.n_emit) for c in members])
        x_ahead = np.stack([self._rows(c.subject, c.k0 + c.n_emit, c.stop) for c in members])
        streams = [self._streams[c.subject] for c in members]
        states = [s.state if s.state is not None else self.estimate.initial() for s in streams]
        est, new = self.estimate(x_now, x_ahead, states)
        for s, st in zip(streams, new, strict=True):
            s.state = st
        return est

    def _rows(self, subject: str, a: int, b: int) -> np.ndarray:
        """Model inputs [b - a, 30] of stream frames a … b - 1 of ``subject``."""
        s = self._streams[subject]
        return s.x[a - s.base : b - s.base]

    def _emit(self, c: _Call, mu, sigma_a, sigma_e) -> PoseFrames:
        """The PoseFrames of call ``c`` (frames k0 … k0 + n_emit - 1), marking them emitted."""
        p = self.params
        s = self._streams[c.subject]
        r0, r1 = c.k0 - s.base, c.k0 - s.base + c.n_emit  # buffer rows
        idx = np.arange(c.k0, c.k0 + c.n_emit, dtype=np.int64)
        flags = np.where(s.missing[r0:r1], np.uint32(PoseFlag.SENSOR_MISSING), np.uint32(0))
        short = (idx < p.past - 1) | (c.stop - 1 - idx < p.future)
        flags = flags | np.where(short, np.uint32(PoseFlag.WARMING_UP), np.uint32(0))
        frames = PoseFrames(
            subject=c.subject,
            t_ns=s.t_ns[r0:r1].copy(),
            mu=mu,
            sigma_aleatoric=sigma_a,
            sigma_epistemic=sigma_e,
            q_world_from_root=s.q6[r0:r1, 5].copy(),
            root_sigma=s.root_sigma[r0:r1].copy(),
            flags=flags.astype(np.uint32),
            rx_ns=np.full(c.n_emit, s.rx_ns[c.stop - 1 - s.base], np.int64),
            index=idx,
            sigma_flag_rad=p.sigma_flag_rad,
        )
        s.n_final = c.k0 + c.n_emit
        self._trim(s)
        return frames

    def _trim(self, s: _Stream) -> None:
        keep_from = max(0, s.n_final - (self.params.past - 1))
        cut = keep_from - s.base
        if cut > 256 or (cut > 0 and s.n_final == s.n_in):
            for f in ("q6", "x", "t_ns", "root_sigma", "missing", "rx_ns"):
                setattr(s, f, getattr(s, f)[cut:])
            s.base = keep_from


def reference_online(x: np.ndarray, estimate: Estimator, past: int = 130, future: int = 30) -> McEstimate:
    """The readable reference of the online mode (Fig. 7.4b), one model call per frame: frame k of
    x [T, 30] predicted from the window of frames k − past + 1 … k + future (cut at the ends).
    :class:`OnlineScheduler` with hop 1 gives the same frames (tests hold them equal)."""
    x = np.asarray(x, dtype=np.float32)
    T = x.shape[0]
    mu = np.zeros((T, features.N_OUTPUTS))
    sa, se = np.zeros_like(mu), np.zeros_like(mu)
    for k in range(T):
        a, b = max(0, k - past + 1), min(T, k + future + 1)
        e = estimate(x[None, a:b], slice(k - a, k - a + 1))
        mu[k], sa[k], se[k] = e.mu[0, 0], e.sigma_aleatoric[0, 0], e.sigma_epistemic[0, 0]
    return McEstimate(mu, sa, se)


def offline_estimate(x: np.ndarray, estimate: Estimator, *, chunk: int = 1200, context: int = 160) -> McEstimate:
    """Whole-sequence bidirectional estimate of x [T, 30] → McEstimate [T, 45].

    The output is cut into chunks of ``chunk`` frames, each run with up to ``context`` frames of
    input on either side (the sequence itself when T ≤ chunk + 2·context), chunks of equal input
    length batched into one call."""
    x = np.asarray(x, dtype=np.float32)
    T = x.shape[0]
    if T == 0:
        z = np.zeros((0, features.N_OUTPUTS))
        return McEstimate(z, z.copy(), z.copy())
    if T <= chunk + 2 * context:
        e = estimate(x[None], slice(None))
        return McEstimate(e.mu[0], e.sigma_aleatoric[0], e.sigma_epistemic[0])
    spans = []
    for a in range(0, T, chunk):
        b = min(T, a + chunk)
        spans.append((a, b, max(0, a - context), min(T, b + context)))
    mu = np.zeros((T, features.N_OUTPUTS))
    sa, se = np.zeros_like(mu), np.zeros_like(mu)
    groups: dict[int, list[tuple[int, int, int, int]]] = {}
    for sp in spans:
        groups.setdefault(sp[3] - sp[2], []).append(sp)
    for length, members in groups.items():
        e = estimate(np.stack([x[s0 : s0 + length] for _, _, s0, _ in members]), slice(None))
        for i, (a, b, s0, _) in enumerate(members):
            mu[a:b] = e.mu[i, a - s0 : b - s0]
            sa[a:b] = e.sigma_aleatoric[i, a - s0 : b - s0]
            se[a:b] = e.sigma_epistemic[i, a - s0 : b - s0]
    return McEstimate(mu, sa, se)


def offline_frames(
    subject: str,
    t_ns,
    q_world_from_segment,
    sensors,
    estimate: Estimator,
    *,
    kind: str = "6param",
    rate_hz: float = 60.0,
    stale=None,
    sigma=None,
    chunk: int = 1200,
    context: int = 160,
    sigma_flag_rad: float = SIGMA_FLAG_RAD,
) -> PoseFrames:
    """A whole recording of segments (q [T, K, 4] of ``sensors``) → PoseFrames [T], offline."""
    x, q_root, missing, rs = SegmentInput(kind, rate_hz).convert(q_world_from_segment, sensors, stale, sigma)
    e = offline_estimate(x, estimate, chunk=chunk, context=context)
    T = x.shape[0]
    return PoseFrames(
        subject=subject,
        t_ns=np.asarray(t_ns, dtype=np.int64).reshape(T),
        mu=e.mu,
        sigma_aleatoric=e.sigma_aleatoric,
        sigma_epistemic=e.sigma_epistemic,
        q_world_from_root=q_root,
        root_sigma=rs,
        flags=np.where(missing, np.uint32(PoseFlag.SENSOR_MISSING), np.uint32(0)).astype(np.uint32),
        rx_ns=np.zeros(T, np.int64),
        index=np.arange(T, dtype=np.int64),
        sigma_flag_rad=sigma_flag_rad,
    )
