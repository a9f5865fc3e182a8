"""The service's batched filter step: ragged ticks of many sensors give exactly each sensor's own filter run."""

from __future__ import annotations

import numpy as np
import pytest

from imocap.core.fusion.flags import Flag
from imocap.core.fusion.run import run_filter
from imocap.core.fusion.state import Ekf2State
from imocap.core.sim import synthesize_recording
from services.fusion import checkpoint as ckpt
from services.fusion.bank import Block, SensorBank

RATE = 200.0


@pytest.fixture(scope="module")
def rec():
    return synthesize_recording("walk", 4.0, RATE, seed=3)


def _hub_times(T: int, offset_ns: int) -> np.ndarray:
    return offset_ns + np.arange(T, dtype=np.int64) * int(1e9 / RATE)


def _streams(rec):
    """Each sensor's own stream: its own time offset (sensors are not sampled together), some bad input."""
    T, S = rec.n_samples, len(rec.sensors)
    acc, gyr, mag = rec.acc.copy(), rec.gyr.copy(), rec.mag.copy()
    t = np.stack([_hub_times(T, 1_000_000_000 + 731_000 * s) for s in range(S)], axis=1)
    gyr[100, 0] = np.nan  # broken gyro sample
    acc[150:160, 1] = 0.0  # zero-norm accelerometer
    t[300, 2] = t[299, 2]  # a repeated time stamp (time not after the previous one)
    return acc, gyr, mag, t


def _ragged_run(rec, acc, gyr, mag, t, rng, join_late: int | None = None):
    """Feed the bank in ticks of random sizes per sensor (0–25 samples each, as messages arrive)."""
    T, S = rec.n_samples, len(rec.sensors)
    bank = SensorBank()
    pos = np.zeros(S, dtype=int)
    outs = {s: [] for s in range(S)}
    while np.any(pos < T):
        blocks = {}
        for s in range(S):
            if join_late is not None and s == join_late and pos[0] < T // 3:
                continue  # this sensor's stream starts later
            n = min(int(rng.integers(0, 26)), T - pos[s])
            if n == 0:
                continue
            k = ("demo/s01", rec.sensors[s])
            if k not in bank:
                bank.add(k, Ekf2State.initial(1, RATE))
            sl = slice(pos[s], pos[s] + n)
            blocks[k] = Block(gyr[sl, s], acc[sl, s], mag[sl, s], t[sl, s])
            pos[s] += n
        for k, o in bank.step(blocks).items():
            outs[rec.sensors.index(k[1])].append(o)
    return bank, {
        s: {f: np.concatenate([getattr(o, f) for o in v]) for f in ("q_world_from_sensor", "cov", "gyro_bias", "flags")}
        for s, v in outs.items()
    }


def test_ragged_batched_ticks_equal_each_sensors_own_offline_run(rec):
    acc, gyr, mag, t = _streams(rec)
    bank, got = _ragged_run(rec, acc, gyr, mag, t, np.random.default_rng(0), join_late=4)
    for s in range(len(rec.sensors)):
        ref = run_filter(acc[:, s], gyr[:, s], mag[:, s], RATE, t_ns=t[:, s])
        # bit-identical: padding rows are ignored by the filter, so batching changes nothing
        assert np.array_equal(got[s]["q_world_from_sensor"], ref.q_world_from_sensor), rec.sensors[s]
        assert np.array_equal(got[s]["cov"], ref.cov)
        assert np.array_equal(got[s]["gyro_bias"], ref.gyro_bias)
        assert np.array_equal(got[s]["flags"], ref.flags)
    # the bad input was flagged where it was put
    assert got[0]["flags"][100] & Flag.GYR_INVALID
    assert np.all(got[1]["flags"][150:160] & Flag.ACC_INVALID)
    assert got[2]["flags"][300] & Flag.TIME_BACKWARDS
    assert all(np.all(np.isfinite(got[s]["q_world_from_sensor"])) for s in got)


def test_one_batched_call_equals_run_block_on_all_sensors_together(rec):
    """With equal ticks the bank is run_block on [T, S] (the core's own batched entry)."""
    from imocap.core.fusion.ekf2 import run_block

    acc, gyr, mag, t = _streams(rec)
    S = len(rec.sensors)
    bank = SensorBank()
    for s in range(S):
        bank.add(("demo/s01", rec.sensors[s]), Ekf2State.initial(1, RATE))
    st = Ekf2State.initial(S, RATE)
    for a in range(0, 400, 10):
        sl = slice(a, a + 10)
        o = bank.step(
            {("demo/s01", n): Block(gyr[sl, s], acc[sl, s], mag[sl, s], t[sl, s]) for s, n in enumerate(rec.sensors)}
        )
        st, ref = run_block(st, gyr[sl], acc[sl], mag[sl], t[sl])
        q = np.stack([o[("demo/s01", n)].q_world_from_sensor for n in rec.sensors], axis=1)
        assert np.array_equal(q, ref["q_world_from_sensor"])
    for s, n in enumerate(rec.sensors):
        mine = bank.state(("demo/s01", n)).to_dict()
        theirs = st.select([s]).to_dict()
        assert all(np.array_equal(mine[f], theirs[f]) for f in theirs)


def test_checkpointed_state_continues_exactly_where_it_stopped(rec, tmp_path):
    """A state saved to disk and loaded again continues bit-identically (resume after SIGTERM)."""
    acc, gyr, mag, t = _streams(rec)
    k = ("demo/s01", rec.sensors[0])
    whole = run_filter(acc[:, 0], gyr[:, 0], mag[:, 0], RATE, t_ns=t[:, 0]).q_world_from_sensor
    bank = SensorBank()
    bank.add(k, Ekf2State.initial(1, RATE))
    cut = 437
    first = bank.step({k: Block(gyr[:cut, 0], acc[:cut, 0], mag[:cut, 0], t[:cut, 0])})[k]
    ck = ckpt.Checkpoint(k[0], k[1], bank.state(k), int(t[cut - 1, 0]), 0, 0, "ekf2/x", "{}")
    ckpt.save(tmp_path, ck)
    back = ckpt.load(tmp_path, *k)
    bank2 = SensorBank()
    bank2.add(k, back.state)
    rest = bank2.step({k: Block(gyr[cut:, 0], acc[cut:, 0], mag[cut:, 0], t[cut:, 0])})[k]
    assert np.array_equal(np.concatenate([first.q_world_from_sensor, rest.q_world_from_sensor]), whole)
    assert back.t_last_ns == int(t[cut - 1, 0]) and (tmp_path / "demo" / "s01" / f"{k[1]}.ckpt").exists()


def test_a_sensor_is_added_once_and_a_bank_without_blocks_does_nothing():
    bank = SensorBank()
    bank.add(("a/b", "x"), Ekf2State.initial(1, 100.0))
    with pytest.raises(ValueError, match="already"):
        bank.add(("a/b", "x"), Ekf2State.initial(1, 100.0))
    with pytest.raises(ValueError, match="one sensor"):
        bank.add(("a/b", "y"), Ekf2State.initial(2, 100.0))
    assert bank.step({}) == {}
