"""Repetitions and range of motion from one joint angle (imocap.core.exercise): counted on known signals."""

import numpy as np
import pytest

from imocap.core.exercise import RepetitionParams, Target, repetitions, summary


def _squats(n=5, rom=(5.0, 80.0), period_s=3.0, rate=60.0, noise=0.0, seed=0):
    t = np.arange(0, n * period_s, 1 / rate)
    lo, hi = rom
    a = lo + (hi - lo) * 0.5 * (1 - np.cos(2 * np.pi * t / period_s))
    return t, a + np.random.default_rng(seed).normal(0, noise, t.shape)


def test_counts_each_excursion_once_with_its_range_of_motion():
    t, a = _squats(n=5, rom=(5.0, 80.0), noise=1.0)
    reps = repetitions(t, a)
    assert len(reps) == 5
    for r in reps:
        assert r.start_s < r.peak_s < r.end_s
        assert r.max_deg == pytest.approx(80.0, abs=2.0)
        assert r.rom_deg == pytest.approx(75.0, abs=3.0)


def test_small_wobbles_are_not_repetitions():
    t = np.arange(0, 10, 1 / 60)
    a = 20 - 4 * np.cos(2 * np.pi * t)  # 8 deg peak to peak, under the 15 deg excursion
    assert repetitions(t, a) == []
    assert len(repetitions(t, a, RepetitionParams(min_excursion_deg=5.0, min_period_s=0.5))) == 10


def test_target_range_reached_or_how_much_was_covered():
    t, a = _squats(n=2, rom=(0.0, 50.0))
    reps = repetitions(t, a, target=Target(0.0, 90.0))
    assert [r.reached for r in reps] == [False, False]
    assert reps[0].coverage == pytest.approx(50 / 90, abs=0.02)
    reps = repetitions(t, a, target=Target(5.0, 45.0))
    assert all(r.reached for r in reps)
    assert summary(reps)["reached"] == 2


def test_inverted_counts_valleys_and_nan_is_held():
    t, a = _squats(n=3, rom=(0.0, -70.0))  # the angle goes negative in the working direction
    a[100:110] = np.nan
    assert len(repetitions(t, -a)) == 3
    assert len(repetitions(t, a, RepetitionParams(invert=True))) == 3


def test_bad_input_says_what_is_wrong():
    with pytest.raises(ValueError, match="two \\[T\\] arrays"):
        repetitions(np.arange(3), np.zeros(4))
    with pytest.raises(ValueError, match="max > min"):
        Target(10.0, 5.0)
    assert repetitions(np.arange(2.0), np.zeros(2)) == []
