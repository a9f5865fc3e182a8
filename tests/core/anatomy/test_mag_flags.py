"""Fusion's "field rejected" verdict on the segment grid: sample and hold over the magnetometer readings,
streaming equal to batch, bad input ignored."""

from __future__ import annotations

import numpy as np
import pytest

from imocap.core.anatomy.mag_flags import MagFlagHold, mag_disturbed_on_grid
from imocap.core.fusion.flags import Flag

DOWN_WEIGHTED, GYRO_ONLY, NO_READING = int(Flag.MAG_DISTURBED), int(Flag.HEADING_GYRO_ONLY), int(Flag.MAG_INVALID)
D = DOWN_WEIGHTED | GYRO_ONLY  # rejected: the heading ran on the gyroscope


def test_a_frame_holds_the_verdict_of_its_sensors_latest_magnetometer_reading():
    t = np.array([0, 10, 20, 30, 40])
    flags = np.array(
        [[0, D], [D, DOWN_WEIGHTED], [GYRO_ONLY | NO_READING, GYRO_ONLY], [0, GYRO_ONLY | NO_READING], [0, 0]]
    )
    got = mag_disturbed_on_grid(t, flags, np.array([-5, 0, 5, 10, 25, 30, 35, 99]))
    want = np.array([[0, 0], [0, 1], [0, 1], [1, 0], [1, 0], [0, 0], [0, 0], [0, 0]], bool)
    # down-weighted alone, or gyro-only heading alone, is no disturbance; a sample without a reading holds the last
    assert np.array_equal(got, want)


def test_streaming_in_pieces_gives_the_batch_bits():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.integers(1, 9, size=200)).astype(np.int64)
    flags = np.where(rng.random((200, 3)) < 0.3, D, 0) | np.where(rng.random((200, 3)) < 0.3, NO_READING, 0)
    grid = np.arange(0, int(t[-1]) + 10, 7, dtype=np.int64)
    want = mag_disturbed_on_grid(t, flags, grid)
    hold = MagFlagHold(["a", "b", "c"])
    got, g0, i = [], 0, 0
    while g0 < grid.size:
        n = int(rng.integers(1, 20))
        for s, name in enumerate(hold.sensors):
            hold.push(name, t[i : i + n], flags[i : i + n, s])
        i += n
        ready = grid[g0:][grid[g0:] <= t[min(i, t.size) - 1]] if i < t.size else grid[g0:]
        got.append(hold.on_grid(ready))
        g0 += ready.size
    assert np.array_equal(np.concatenate(got), want)


def test_unknown_sensors_repeated_samples_and_missing_flags_are_harmless():
    hold = MagFlagHold(["a"])
    hold.push("zz", [5], [D])
    hold.push("a", [10, 20], [D, 0])
    hold.push("a", [15, 20], [0, D])  # not after the newest sample: ignored
    hold.push("a", [30], None)
    assert hold.on_grid(np.array([12, 22, 31])).ravel().tolist() == [True, False, False]
    with pytest.raises(ValueError, match="flags have shape"):
        mag_disturbed_on_grid(np.arange(3), np.zeros(3), np.arange(2))
