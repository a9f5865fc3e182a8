"""The magnetometer-robust mode: the switch's hysteresis, and two models behind one scheduler with no lost,
repeated or cold frames at a switch."""

from __future__ import annotations

import numpy as np
import pytest
from pose_helpers import SENSORS, fake_estimate, segment_motion

from imocap.core.pose.mode import FULL, MAG_FREE, ModeParams, ModeState, disturbed_frames, mode_step
from imocap.core.pose.online import OnlineScheduler, PoseFlag, PoseFrames, WindowParams
from imocap.core.pose.switching import ModeSwitchingScheduler

MS = 1_000_000
STEP = 16_666_667  # ns, 60 Hz


def run_mode(params, t, d, pieces=1):
    state, out = ModeState(), []
    for part in np.array_split(np.arange(len(t)), pieces):
        state, m = mode_step(params, state, t[part], d[part])
        out.append(m)
    return np.concatenate(out)


def test_a_flicker_does_not_switch_a_held_disturbance_does_and_the_return_waits_for_a_long_clear_spell():
    p = ModeParams(enter_ms=500, leave_s=2.0)
    t = np.arange(600, dtype=np.int64) * STEP  # 10 s
    s = t / 1e9
    d = ((s > 1.0) & (s < 1.4)) | ((s >= 3.0) & (s < 6.0)) | ((s >= 6.5) & (s < 6.6))
    free = run_mode(p, t, d)
    on = np.flatnonzero(np.diff(free.astype(int)) == 1) + 1
    off = np.flatnonzero(np.diff(free.astype(int)) == -1) + 1
    assert len(on) == 1 and len(off) == 1  # the 0.4-s flicker never switched, the 0.1-s one never switched back
    assert t[on[0]] - t[np.argmax(s >= 3.0)] >= 500 * MS > t[on[0] - 1] - t[np.argmax(s >= 3.0)]
    assert s[off[0]] == pytest.approx(6.6 + 2.0, abs=1 / 60)  # clear for 2 s after the last disturbed frame
    assert np.array_equal(run_mode(p, t, d, pieces=37), free)  # message sizes do not matter


def test_disturbed_frames_reads_the_models_sensors_only_and_older_producers_are_clear():
    bits = np.zeros((3, 7), bool)
    bits[0, SENSORS.index("head")] = True
    bits[1, 6] = True  # a seventh sensor the model does not read
    names = [*SENSORS, "chest"]
    assert disturbed_frames(3, bits, names, SENSORS).tolist() == [True, False, False]
    assert disturbed_frames(3, None, names, SENSORS).tolist() == [False] * 3
    with pytest.raises(ValueError, match="≥ 0"):
        ModeParams(enter_ms=-1)


P, F, H = 12, 4, 3


def mag_free_estimate(x, keep=slice(None)):
    """The fake model plus 100 on μ, so that a frame shows which model computed it."""
    e = fake_estimate(x, keep)
    return type(e)(e.mu + 100.0, e.sigma_aleatoric, e.sigma_epistemic)


def two_models(params=WindowParams(past=P, future=F, hop=H, samples=1), with_mag_free=True):
    full = OnlineScheduler(fake_estimate, params)
    if not with_mag_free:
        return ModeSwitchingScheduler({FULL: full}, ModeParams(enter_ms=100, leave_s=0.3))
    free = OnlineScheduler(mag_free_estimate, params, kind="3param_rate")
    return ModeSwitchingScheduler({FULL: full, MAG_FREE: free}, ModeParams(enter_ms=100, leave_s=0.3))


def feed(sched, q, disturbed, rng):
    """Push q [T, 6, 4] in random chunks (disturbed: bool [T] on the head), stepping after each; flush."""
    bits = np.zeros((len(q), 6), bool)
    bits[:, SENSORS.index("head")] = disturbed
    got, a, modes = [], 0, []
    while a < len(q):
        b = min(len(q), a + int(rng.integers(1, 6)))
        sched.push("a/b", np.arange(a, b) * STEP, q[a:b], SENSORS, mag_disturbed=bits[a:b])
        a = b
        fr = sched.step().get("a/b")
        if fr is not None:
            got.append(fr)
            modes += [sched.mode("a/b")] * len(fr)
    fr = sched.flush("a/b")
    got.append(fr)
    modes += [sched.mode("a/b")] * len(fr)
    return PoseFrames.concat(got), np.array(modes)


def test_a_switch_and_back_loses_no_frame_repeats_none_and_each_model_sees_a_full_window():
    T = 150
    q = segment_motion(T, seed=4)
    s = np.arange(T) / 60
    disturbed = (s >= 0.5) & (s < 1.2)
    sched = two_models()
    fr, modes = feed(sched, q, disturbed, np.random.default_rng(0))
    assert fr.index.tolist() == list(range(T)) and fr.t_ns.tolist() == (np.arange(T) * STEP).tolist()
    assert sched.switches == 2 and sched.pending("a/b") == 0 and sched.modes() == {"a/b": FULL}
    from_free = fr.mu[:, 0] > 50
    assert np.array_equal(from_free, modes == MAG_FREE)  # mode() names the model that computed the frames
    first, last = np.flatnonzero(from_free)[[0, -1]]
    assert not from_free[:first].any() and from_free[first : last + 1].all() and not from_free[last + 1 :].any()
    # switched at 0.6 s (held 100 ms) and back at 1.5 s (clear 0.3 s): the frames not yet emitted then, at most
    # future + hop - 1 + a message's, went to the new model
    lead = (F + H - 1 + 4) / 60
    assert 0.6 - lead <= s[first] <= 0.6 and 1.5 - lead <= s[last + 1] <= 1.5 + 1e-9
    # warm at once: each model's frames equal that model run alone on the whole stream (same windows)
    for est, kind, rows in ((mag_free_estimate, "3param_rate", from_free), (fake_estimate, "6param", ~from_free)):
        alone = OnlineScheduler(est, sched.window, kind=kind)
        alone.push("a/b", np.arange(T) * STEP, q, SENSORS)
        ref = PoseFrames.concat([alone.step()["a/b"], alone.flush("a/b")])
        assert np.allclose(fr.mu[rows], ref.mu[rows]) and np.array_equal(fr.flags[rows], ref.flags[rows])
    warm = (fr.flags & PoseFlag.WARMING_UP) != 0
    assert warm.tolist() == [(i < P - 1) or (i > T - 1 - F) for i in range(T)]  # start and flushed end only


def test_a_switch_in_a_young_stream_flags_the_short_window_and_without_a_mag_free_model_nothing_switches():
    T = 40
    q = segment_motion(T, seed=5)
    disturbed = np.ones(T, bool)
    fr, modes = feed(
        two_models(WindowParams(past=30, future=F, hop=H, samples=1)), q, disturbed, np.random.default_rng(1)
    )
    assert fr.index.tolist() == list(range(T)) and (modes == MAG_FREE).any()
    assert ((fr.flags[: 30 - 1] & PoseFlag.WARMING_UP) != 0).all()
    sched = two_models(with_mag_free=False)
    fr, modes = feed(sched, q, disturbed, np.random.default_rng(1))
    assert fr.index.tolist() == list(range(T)) and set(modes) == {FULL} and sched.switches == 0
