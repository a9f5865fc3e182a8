"""Sequence/clock tracking: the vectorised path equals the per-frame reference on any stream."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from imocap.core.hub.timeline import Timeline


@st.composite
def streams(draw):
    F = draw(st.integers(1, 200))
    seed = draw(st.integers(0, 2**31))
    rng = np.random.default_rng(seed)
    period = draw(st.sampled_from([1000, 2000, 16667, 10000]))
    steps = np.ones(F, np.int64)
    # anomalies: gaps, duplicates, restarts, clock jumps
    n_anom = draw(st.integers(0, 5))
    for _ in range(n_anom):
        i = int(rng.integers(0, F))
        steps[i] = int(rng.choice([0, 2, 5, -3, 40000]))
    seq = (int(rng.integers(0, 65536)) + np.cumsum(steps)) % 65536
    t = (int(rng.integers(0, 2**32)) + np.cumsum(steps * period)) % 2**32
    for _ in range(draw(st.integers(0, 3))):
        i = int(rng.integers(0, F))
        t[i:] = (t[i:] + int(rng.choice([-700_000, 500_000, 3]))) % 2**32
    cuts = sorted(set(draw(st.lists(st.integers(0, F), max_size=4))))
    return seq, t, cuts


@settings(max_examples=300, deadline=None)
@given(streams())
def test_vectorised_timeline_equals_per_frame_reference(case):
    seq, t, cuts = case
    rx = np.arange(seq.shape[0]) * 1_000_000
    ref = Timeline()
    expected = [ref.step(s, x, r) for s, x, r in zip(seq, t, rx, strict=True)]
    fast = Timeline()
    got = []
    bounds = [0, *cuts, seq.shape[0]]
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        if b > a:
            k, u, tn = fast.process(seq[a:b], t[a:b], rx[a:b])
            got += list(zip(k.tolist(), u.tolist(), tn.tolist(), strict=True))
    assert got == [(bool(k), int(u), int(tn)) for k, u, tn in expected]
    assert fast.stats == ref.stats


def test_kept_hub_time_always_increases():
    tl = Timeline()
    t = np.arange(100) * 1000
    t[50:] -= 200_000  # the clock goes back
    keep, _, t_ns = tl.process(np.arange(100), t % 2**32, np.zeros(100))
    assert keep.all() and np.all(np.diff(t_ns) > 0) and tl.stats.clock_jumps == 1
