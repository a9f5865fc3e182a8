"""Many subjects on two models: the full (6-parameter) one, and the magnetometer-free one while a subject's
magnetometers are disturbed (the switch and its hysteresis: :mod:`imocap.core.pose.mode`).

:class:`ModeSwitchingScheduler` has the public API of :class:`~imocap.core.pose.online.OnlineScheduler`
(push / step / flush / drop / due / pending / idle_s / subjects) over one OnlineScheduler per model, and
built on nothing else of theirs. Each subject lives in exactly one of them at a time.

No gap, no duplicate. Every frame not yet emitted, and the ``warm`` frames before the first of them (``past``
rounded up to whole hops), are kept per subject (as pushed, the six input sensors only). At a switch the old
scheduler forgets the subject (its unemitted frames are not computed there), and those kept frames are
pushed into the new one: its window is warm at once, the frames it emits that were emitted already are
discarded, and the rest follow on without a gap — each input frame still gets exactly one output frame,
``index`` counting the subject's whole stream. Whole hops keep the new scheduler's calls on the frames the
old one's would have started at, and one frame more than ``past - 1`` gives the first frame of a window its
angular rate (3param_rate), so a switched frame sees exactly the window it would have seen had the model
run all along (tests/core/pose/test_mode_switch.py holds them equal). Where fewer frames were kept (a
young stream), the new scheduler flags its first frames WARMING_UP, as at a stream's start. The warm-up costs the
new scheduler's compute of the re-pushed frames once per switch (docs/benchmarks.md).

A frame's mode is the model that computed it: all frames one :meth:`step` or :meth:`flush` returns for a
subject come from one model, and :meth:`mode` says which (the switch happens in :meth:`push` only).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from imocap.core.pose import features
from imocap.core.pose.mode import FULL, MAG_FREE, ModeParams, ModeState, disturbed_frames, mode_step
from imocap.core.pose.online import OnlineScheduler, PoseFrames

#: The sensors the model reads, in the order kept frames are stored (the five end segments, then the pelvis).
MODEL_SENSORS = (*features.INPUT_SENSORS, features.ROOT_SENSOR)


@dataclass
class _Kept:
    """A subject's recent frames as pushed (six sensors): t [H], q [H, 6, 4], stale [H, 6], sigma [H, 6], rx [H]."""

    t_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    q: np.ndarray = field(default_factory=lambda: np.zeros((0, 6, 4)))
    stale: np.ndarray = field(default_factory=lambda: np.zeros((0, 6), bool))
    sigma: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    rx_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    def append(self, t, q, stale, sigma, rx) -> None:
        self.t_ns = np.concatenate([self.t_ns, t])
        self.q = np.concatenate([self.q, q])
        self.stale = np.concatenate([self.stale, stale])
        self.sigma = np.concatenate([self.sigma, sigma])
        self.rx_ns = np.concatenate([self.rx_ns, rx])

    def keep_last(self, n: int) -> None:
        cut = max(0, len(self.t_ns) - n)
        if cut:
            for f in ("t_ns", "q", "stale", "sigma", "rx_ns"):
                setattr(self, f, getattr(self, f)[cut:])


@dataclass
class _Subject:
    model: str = FULL
    state: ModeState = field(default_factory=ModeState)
    kept: _Kept = field(default_factory=_Kept)
    n_in: int = 0  # frames pushed
    next_index: int = 0  # stream index of the next frame to emit
    offset: int = 0  # stream index of the current scheduler's frame 0
    skip: int = 0  # the current scheduler's first `skip` frames were emitted already (by the other model)


class ModeSwitchingScheduler:
    """OnlineScheduler's API over ``schedulers`` {FULL: …, MAG_FREE: …} (see the module docstring).

    schedulers: one OnlineScheduler per model, the same WindowParams; without MAG_FREE nothing ever switches.
    params: the switch's hysteresis. ``switches`` counts switches made.
    """

    def __init__(self, schedulers: dict[str, OnlineScheduler], params: ModeParams = ModeParams()) -> None:
        if FULL not in schedulers or set(schedulers) - {FULL, MAG_FREE}:
            raise ValueError(f"mode switch: give schedulers for {FULL!r} and optionally {MAG_FREE!r}")
        self.schedulers = dict(schedulers)
        self.params = params
        self.window = w = schedulers[FULL].params
        self.warm = -(-w.past // w.hop) * w.hop  # frames kept before the first unemitted one (module docstring)
        self._subjects: dict[str, _Subject] = {}
        self.switches = 0

    # --- the OnlineScheduler API

    @property
    def subjects(self) -> list[str]:
        return list(self._subjects)

    @property
    def calls(self) -> int:
        return sum(s.calls for s in self.schedulers.values())

    @property
    def rows(self) -> int:
        return sum(s.rows for s in self.schedulers.values())

    @property
    def model_s(self) -> float:
        return sum(s.model_s for s in self.schedulers.values())

    def mode(self, subject: str) -> str:
        """FULL or MAG_FREE: the model ``subject`` runs on now (and that computed its last returned frames)."""
        return self._subjects[subject].model

    def modes(self) -> dict[str, str]:
        """{subject: FULL or MAG_FREE} of every subject, a copy (safe to read from another thread)."""
        return {k: s.model for k, s in list(self._subjects.items())}

    def pending(self, subject: str) -> int:
        s = self._subjects[subject]
        return s.n_in - s.next_index

    def idle_s(self, subject: str) -> float:
        return self.schedulers[self._subjects[subject].model].idle_s(subject)

    def due(self) -> list[str]:
        return [k for sch in self.schedulers.values() for k in sch.due()]

    def push(
        self, subject: str, t_ns, q_world_from_segment, sensors, stale=None, sigma=None, rx_ns=0, mag_disturbed=None
    ) -> int:
        """As OnlineScheduler.push, plus mag_disturbed bool [T, K] (None: not disturbed); may switch the
        subject's model (after these frames are in). Raises features.FeatureError as OnlineScheduler.push."""
        s = self._subjects.get(subject) or _Subject()
        idx, root = features.sensor_order(sensors)  # FeatureError before anything is added
        cols = [*idx, root]
        q = np.asarray(q_world_from_segment, dtype=float)[:, cols]
        T = q.shape[0]
        st = np.zeros((T, 6), bool) if stale is None else np.asarray(stale, bool)[:, cols]
        sg = np.zeros((T, 6)) if sigma is None else np.asarray(sigma, float)[:, cols]
        t = np.asarray(t_ns, dtype=np.int64).reshape(T)
        rx = np.broadcast_to(np.asarray(rx_ns, dtype=np.int64), (T,))
        self.schedulers[s.model].push(subject, t, q, MODEL_SENSORS, stale=st, sigma=sg, rx_ns=rx)
        self._subjects[subject] = s
        s.kept.append(t, q, st, sg, rx)
        s.n_in += T
        bits = disturbed_frames(T, mag_disturbed, sensors, MODEL_SENSORS)
        s.state, free = mode_step(self.params, s.state, t, bits)
        want = MAG_FREE if T and free[-1] and MAG_FREE in self.schedulers else FULL
        if want != s.model:
            self._switch(subject, s, want)
        s.kept.keep_last(self.warm + self.pending(subject))
        return T

    def step(self) -> dict[str, PoseFrames]:
        out = {}
        for sch in self.schedulers.values():
            for k, frames in sch.step().items():
                kept = self._rebase(k, frames)
                if kept is not None:
                    out[k] = kept
        return out

    def flush(self, subject: str) -> PoseFrames | None:
        s = self._subjects.get(subject)
        if s is None:
            return None
        frames = self.schedulers[s.model].flush(subject)
        return None if frames is None else self._rebase(subject, frames)

    def drop(self, subject: str) -> None:
        for sch in self.schedulers.values():
            sch.drop(subject)
        self._subjects.pop(subject, None)

    # --- internals

    def _switch(self, subject: str, s: _Subject, want: str) -> None:
        """Move ``subject`` to the scheduler ``want``, warmed with its kept frames (module docstring)."""
        self.schedulers[s.model].drop(subject)
        k = s.kept
        n = min(len(k.t_ns), self.warm + self.pending(subject))
        k.keep_last(n)
        self.schedulers[want].drop(subject)
        self.schedulers[want].push(subject, k.t_ns, k.q, MODEL_SENSORS, stale=k.stale, sigma=k.sigma, rx_ns=k.rx_ns)
        s.offset = s.n_in - n
        s.skip = s.next_index - s.offset
        s.model = want
        self.switches += 1

    def _rebase(self, subject: str, frames: PoseFrames) -> PoseFrames | None:
        """Frames of the current scheduler on the subject's stream index, those emitted already left out."""
        s = self._subjects[subject]
        keep = frames.index >= s.skip
        if not keep.any():
            return None
        n = len(frames)
        parts = {}
        for f in dataclasses.fields(frames):  # every per-frame array sliced, whatever PoseFrames holds
            v = getattr(frames, f.name)
            parts[f.name] = v[keep] if isinstance(v, np.ndarray) and v.ndim and v.shape[0] == n else v
        parts["index"] = parts["index"] + s.offset
        out = PoseFrames(**parts)
        s.next_index = int(out.index[-1]) + 1
        return out
