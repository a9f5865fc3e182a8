"""The filter states of every sensor one fusion replica handles, stepped together in one call.

A replica keeps the EKF#2 state of all its sensors packed, one row per sensor (``X [S, N_ROWS]``,
the layout of :mod:`imocap.core.fusion.state`), and runs each tick's samples of *all* sensors in
one call of the compiled filter loop. Sensors arrive as separate streams, ~10 samples a message,
not at the same instants and not always the same number per tick, so the tick's block
``[T, S, 3]`` is ragged: sensor s has T_s ≤ T real samples. The rows after them are *padding*
with a hub time not after the sensor's previous one; the filter treats such a row as a sample
whose time went backwards — it writes the unchanged state as output and changes nothing
(ekf2.py, step 1) — and the padded outputs are thrown away. So batching changes no result:
each sensor's outputs are exactly those of the filter run over that sensor's stream alone
(tests/services/fusion/test_fusion_bank.py holds them equal to ``run_block`` and ``run_filter``).

Why not call :func:`imocap.core.fusion.ekf2.run_block` per tick: it packs and unpacks the
``Ekf2State`` dict (about 70 arrays) on every call, several times the filter work of a 60-sample
tick (bench/fusion_service_bench.py). The bank keeps the packed array between ticks and calls
:func:`imocap.core.fusion.ekf2.step_packed`, the same compiled loop on a packed state in place;
it unpacks one sensor to an ``Ekf2State`` only to save a checkpoint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from imocap.core.fusion.ekf2 import step_packed
from imocap.core.fusion.params import DEFAULT, Ekf2Params, params_array
from imocap.core.fusion.state import N_ROWS, OFFSETS, Ekf2State
from services.fusion.checkpoint import PackedState

SensorKey = tuple[str, str]  # (subject, sensor)

_HAS_T = OFFSETS["has_t_prev"]


@dataclass
class Block:
    """T_s samples of one sensor for a tick: gyr rad/s, acc m/s², mag µT [T_s, 3]; t_ns [T_s] int64 hub time."""

    gyr: np.ndarray
    acc: np.ndarray
    mag: np.ndarray
    t_ns: np.ndarray

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])


@dataclass
class BlockOutput:
    """Filter outputs of one sensor's block: q [T_s, 4], cov [T_s, 3, 3] rad², gyro_bias [T_s, 3] rad/s,
    flags [T_s] uint16 (imocap.core.fusion.flags.Flag)."""

    q_world_from_sensor: np.ndarray
    cov: np.ndarray
    gyro_bias: np.ndarray
    flags: np.ndarray


class SensorBank:
    """Packed EKF#2 states of S sensors, by (subject, sensor); see the module docstring."""

    def __init__(self, params: Ekf2Params = DEFAULT) -> None:
        self.params = params
        self._pv = params_array(params)
        self.keys: list[SensorKey] = []
        self.index: dict[SensorKey, int] = {}
        self.X = np.empty((0, N_ROWS))
        self.t_prev = np.zeros(0, dtype=np.int64)

    def __len__(self) -> int:
        return len(self.keys)

    def __contains__(self, key: SensorKey) -> bool:
        return key in self.index

    def add(self, key: SensorKey, state: Ekf2State) -> None:
        """Add one sensor with its state (``Ekf2State`` of one sensor: initial, or from a checkpoint)."""
        if key in self.index:
            raise ValueError(f"fusion: sensor {key[0]} {key[1]} is already in the bank")
        if state.n_sensors != 1:
            raise ValueError(f"fusion: add one sensor's state at a time (got {state.n_sensors})")
        self.index[key] = len(self.keys)
        self.keys.append(key)
        self.X = np.ascontiguousarray(np.vstack([self.X, state.pack()]))
        self.t_prev = np.concatenate([self.t_prev, state.t_prev_ns.astype(np.int64)])

    def state(self, key: SensorKey) -> Ekf2State:
        """The current state of one sensor (a copy), e.g. to save it."""
        i = self.index[key]
        return Ekf2State.unpack(self.X[i : i + 1], self.t_prev[i : i + 1])

    def packed(self, key: SensorKey) -> PackedState:
        """The current state of one sensor as packed (a copy of its row), e.g. to save it without unpacking."""
        i = self.index[key]
        return PackedState(self.X[i].copy(), int(self.t_prev[i]))

    def step(self, blocks: dict[SensorKey, Block]) -> dict[SensorKey, BlockOutput]:
        """Run every sensor's block of this tick in one filter call; returns each sensor's outputs.

        Sensors without a block this tick are left out of the call (their state does not move).
        """
        items = [(k, b) for k, b in blocks.items() if len(b)]
        if not items:
            return {}
        idx = np.array([self.index[k] for k, _ in items], dtype=np.intp)
        blocks_ = [b for _, b in items]
        if all(len(b) == len(blocks_[0]) for b in blocks_):  # the usual tick: no padding
            g, a, m = (np.stack([getattr(b, f) for b in blocks_], axis=1) for f in ("gyr", "acc", "mag"))
            tt = np.stack([np.asarray(b.t_ns, dtype=np.int64) for b in blocks_], axis=1)
        else:
            g, a, m, tt = self._padded(blocks_, idx, self.t_prev[idx])
        q, cov, bias, flags = self.step_arrays(idx, g, a, m, tt)
        return {
            k: BlockOutput(q[s, :n], cov[s, :n], bias[s, :n], flags[s, :n])
            for s, (k, n) in enumerate((k, len(b)) for k, b in items)
        }

    def step_arrays(
        self, idx: np.ndarray, gyr: np.ndarray, acc: np.ndarray, mag: np.ndarray, t_ns: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """One filter call for the sensors in rows ``idx`` [S] of the bank: gyr rad/s, acc m/s², mag µT
        [T, S, 3], t_ns [T, S] int64 hub time (padded as :meth:`step` pads). Returns sensor-major copies
        ([S, T, ...], so that each sensor's rows are one contiguous view): q_world_from_sensor [S, T, 4],
        cov [S, T, 3, 3] rad², gyro_bias [S, T, 3] rad/s, flags [S, T] uint16."""
        t_prev = self.t_prev[idx]  # a copy (fancy index), stepped in place
        X = np.ascontiguousarray(self.X[idx])
        o = step_packed(X, t_prev, gyr, acc, mag, t_ns, self.params, params_vector=self._pv)
        self.X[idx] = X
        self.t_prev[idx] = t_prev
        return tuple(
            np.ascontiguousarray(o[f].swapaxes(0, 1)) for f in ("q_world_from_sensor", "cov", "gyro_bias", "flags")
        )

    def _padded(self, blocks: list[Block], idx: np.ndarray, t_prev: np.ndarray) -> tuple[np.ndarray, ...]:
        """A ragged tick's inputs [T, S, 3] and times [T, S], T the longest block, the rest padded (module
        docstring)."""
        S, T = len(blocks), max(len(b) for b in blocks)
        g = np.full((T, S, 3), np.nan)
        a = np.full((T, S, 3), np.nan)
        m = np.full((T, S, 3), np.nan)
        tt = np.empty((T, S), dtype=np.int64)
        for s, b in enumerate(blocks):
            n = len(b)
            g[:n, s], a[:n, s], m[:n, s] = b.gyr, b.acc, b.mag
            t = np.asarray(b.t_ns, dtype=np.int64)
            tt[:n, s] = t
            if n < T:
                # padding: not after the sensor's last time, whatever the block does (ignored rows)
                tt[n:, s] = min(int(t.min()), int(t_prev[s])) if self.X[idx[s], _HAS_T] > 0.5 else int(t.min())
        return g, a, m, tt


def warm_up(params: Ekf2Params = DEFAULT) -> float:
    """One filter step on a scratch bank, so that loading the compiled filter (or, in a fresh environment,
    compiling it: ~35 s on a cold cache) happens now rather than when the first samples wait for it.
    Returns the seconds it took."""
    import time

    t0 = time.monotonic()
    bank = SensorBank(params)
    bank.add(("warm/up", "x"), Ekf2State.initial(1, 100.0, params))
    z = np.zeros((2, 3))
    bank.step({("warm/up", "x"): Block(z, z + [0.0, 0.0, 9.81], z + [20.0, 0.0, -40.0], np.array([0, 10**7]))})
    return time.monotonic() - t0
