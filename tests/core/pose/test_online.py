"""Online sliding-window scheduler: exact frame bookkeeping, batching, warm-up and stale flags."""

from __future__ import annotations

import numpy as np
import pytest
from pose_helpers import SENSORS, fake_estimate, segment_motion

from imocap.core.pose import features
from imocap.core.pose.online import (
    OnlineScheduler,
    PoseFlag,
    PoseFrames,
    WindowParams,
    offline_estimate,
    offline_frames,
    reference_online,
    sensor_names,
)

P, F, H = 10, 4, 3


def _feed(sched, streams, chunks, rng, flush=True):
    """Push each subject's frames in chunks of random size (1..chunks), stepping after every push;
    returns {subject: PoseFrames} of everything emitted, checking finality on the way."""
    got: dict[str, list[PoseFrames]] = {k: [] for k in streams}
    pos = dict.fromkeys(streams, 0)
    while any(pos[k] < len(q) for k, q in streams.items()):
        for k, q in streams.items():
            if pos[k] >= len(q):
                continue
            n = int(rng.integers(1, chunks + 1))
            a, b = pos[k], min(len(q), pos[k] + n)
            sched.push(k, np.arange(a, b) * 1000, q[a:b], SENSORS)
            pos[k] = b
            for kk, fr in sched.step().items():
                # a frame is emitted only when its `future` frames have arrived
                assert fr.index.max() + sched.params.future < pos[kk]
                got[kk].append(fr)
    if flush:
        for k in streams:
            fr = sched.flush(k)
            if fr is not None:
                got[k].append(fr)
    return {k: PoseFrames.concat(v) for k, v in got.items() if v}


def test_every_input_frame_gets_exactly_one_output_frame_from_its_own_input():
    streams = {f"demo/s{i}": segment_motion(57 + 13 * i, seed=i) for i in range(3)}
    sched = OnlineScheduler(fake_estimate, WindowParams(past=P, future=F, hop=H, samples=1))
    out = _feed(sched, streams, chunks=5, rng=np.random.default_rng(0))
    for k, q in streams.items():
        fr = out[k]
        T = len(q)
        assert fr.index.tolist() == list(range(T))
        assert fr.t_ns.tolist() == (np.arange(T) * 1000).tolist()
        x = features.model_inputs(q, "6param", SENSORS)
        assert np.array_equal(fr.mu[:, :30], x)  # frame k's output sits at frame k's position
        warm = (fr.flags & PoseFlag.WARMING_UP) != 0
        # warming up: fewer than `past` frames up to k (start) or fewer than `future` after (flushed end)
        assert warm.tolist() == [(i < P - 1) or (i > T - 1 - F) for i in range(T)]
        assert np.array_equal(fr.q_world_from_root, q[:, 5])
        assert sched.pending(k) == 0


def test_batching_subjects_gives_the_same_frames_as_one_at_a_time():
    streams = {f"demo/s{i}": segment_motion(80, seed=10 + i) for i in range(4)}
    params = WindowParams(past=P, future=F, hop=H, samples=1)
    together = _feed(OnlineScheduler(fake_estimate, params), streams, 4, np.random.default_rng(1))
    for k, q in streams.items():
        alone = _feed(OnlineScheduler(fake_estimate, params), {k: q}, 4, np.random.default_rng(2))[k]
        for f in ("index", "t_ns", "mu", "sigma_aleatoric", "sigma_epistemic", "flags"):
            assert np.array_equal(getattr(alone, f), getattr(together[k], f)), f


def test_message_sizes_do_not_change_the_output():
    q = segment_motion(90, seed=3)
    params = WindowParams(past=P, future=F, hop=H, samples=1)
    one = _feed(OnlineScheduler(fake_estimate, params), {"a/b": q}, 1, np.random.default_rng(0))["a/b"]
    big = _feed(OnlineScheduler(fake_estimate, params), {"a/b": q}, 17, np.random.default_rng(0))["a/b"]
    assert np.array_equal(one.mu, big.mu) and np.array_equal(one.flags, big.flags)


def test_steady_state_runs_all_due_subjects_in_one_call_with_full_windows():
    calls = []

    def est(x, keep):
        calls.append(x.shape)
        return fake_estimate(x, keep)

    params = WindowParams(past=P, future=F, hop=H, samples=1)
    sched = OnlineScheduler(est, params)
    qs = {f"demo/s{i}": segment_motion(60, seed=i) for i in range(5)}
    for t in range(60):
        for k, q in qs.items():
            sched.push(k, [t], q[t : t + 1], SENSORS)
        calls.clear()
        out = sched.step()
        if out:
            assert all(len(fr) == H for fr in out.values())
            if t > 2 * P + F:  # past the warm-up every subject is due at the same frame
                assert calls == [(5, params.window, 30)]


def test_default_window_is_the_thesis_160_frames():
    p = WindowParams()
    assert (p.past, p.future, p.hop, p.samples) == (130, 30, 1, 8)
    assert p.window == 160
    assert WindowParams(hop=10).window == 169


def test_a_stale_sensor_flags_only_its_frames():
    q = segment_motion(40, seed=4)
    stale = np.zeros((40, 6), bool)
    stale[20:23, 2] = True
    q = q.copy()
    q[30, 0] = np.nan  # a broken quaternion: replaced by the last good one and flagged
    sched = OnlineScheduler(fake_estimate, WindowParams(past=P, future=F, hop=H, samples=1))
    sched.push("a/b", np.arange(40), q, SENSORS, stale=stale)
    fr = PoseFrames.concat([sched.step()["a/b"], sched.flush("a/b")])
    missing = np.flatnonzero(fr.flags & PoseFlag.SENSOR_MISSING).tolist()
    assert missing == [20, 21, 22, 30]
    x29 = features.model_inputs(q[29:30], "6param", SENSORS)
    q_fix = q[30:31].copy()
    q_fix[0, 0] = q[29, 0]
    assert np.array_equal(fr.mu[30, :30], features.model_inputs(q_fix, "6param", SENSORS)[0])
    assert np.isfinite(fr.mu).all() and x29.shape == (1, 30)


def test_pushes_of_3param_rate_inputs_match_the_whole_sequence():
    q = segment_motion(30, seed=5)
    sched = OnlineScheduler(fake_estimate, WindowParams(past=P, future=F, hop=1, samples=1), kind="3param_rate")
    for t in range(30):
        sched.push("a/b", [t], q[t : t + 1], SENSORS)
    fr = PoseFrames.concat([sched.step()["a/b"], sched.flush("a/b")])
    x = features.model_inputs(q, "3param_rate", SENSORS)
    assert np.allclose(fr.mu[1:, :30], x[1:], atol=1e-6)  # frame 0 has no predecessor in either


def test_a_missing_input_sensor_is_refused_with_its_name():
    sched = OnlineScheduler(fake_estimate, WindowParams(past=P, future=F))
    with pytest.raises(features.FeatureError, match="head"):
        sched.push("a/b", [0], segment_motion(1)[:, [0, 1, 2, 3, 5]], [s for s in SENSORS if s != "head"])
    assert sched.subjects == []


def test_segment_names_map_to_sensor_names():
    assert sensor_names(["left_elbow", "right_elbow", "left_knee", "right_knee", "head", "pelvis"]) == SENSORS
    assert sensor_names(["x"], ["left_wrist"]) == ["left_wrist"]


def test_offline_chunks_cover_every_frame_once():
    q = segment_motion(700, seed=6)
    x = features.model_inputs(q, "6param", SENSORS)
    e = offline_estimate(x, fake_estimate, chunk=100, context=20)
    assert np.array_equal(e.mu[:, :30], x)
    whole = offline_estimate(x, fake_estimate, chunk=1000, context=20)
    assert np.array_equal(whole.mu, fake_estimate(x[None]).mu[0])
    fr = offline_frames("a/b", np.arange(700), q, SENSORS, fake_estimate, chunk=100, context=20)
    assert len(fr) == 700 and fr.joint_rotvec().shape == (700, 24, 3)
    sa, se = fr.sigmas()
    assert sa.shape == (700, 24, 3) and np.allclose(sa[:, 1], 0.1) and np.all(sa[:, 0] == 0)


def test_high_sigma_joints_are_flagged_uncertain():
    fr = offline_frames("a/b", np.arange(5), segment_motion(5), SENSORS, fake_estimate, sigma_flag_rad=0.05)
    assert np.all(fr.all_flags() & PoseFlag.UNCERTAIN)
    assert fr.uncertain()[0] == sum(1 << j for j in features.MAJOR_JOINTS)
    fr2 = offline_frames("a/b", np.arange(5), segment_motion(5), SENSORS, fake_estimate)
    assert not np.any(fr2.all_flags() & PoseFlag.UNCERTAIN)


def test_hop_one_equals_the_per_frame_reference_window():
    q = segment_motion(60, seed=7)
    sched = OnlineScheduler(fake_estimate, WindowParams(past=P, future=F, hop=1, samples=1))
    for t in range(60):
        sched.push("a/b", [t], q[t : t + 1], SENSORS)
    fr = PoseFrames.concat([f for f in (sched.step().get("a/b"),) if f is not None])
    ref = reference_online(features.model_inputs(q, "6param", SENSORS), fake_estimate, past=P, future=F)
    assert fr.index.tolist() == list(range(60 - F))  # the last F frames wait for their future
    assert np.array_equal(fr.mu, ref.mu[: 60 - F])
