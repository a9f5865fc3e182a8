"""``imocap pose serve`` as a real process on a real router: one PoseFrame per segment frame, exactly."""

from __future__ import annotations

import time

import numpy as np
import pytest

from imocap.bus import codec, keys
from imocap.bus.lossless import declare_lossless_publisher
from imocap.core.body.sites import SENSOR_NAMES
from imocap.core.fusion.sharding import shard_of
from imocap.core.pose.online import PoseFlag
from imocap.runtime.pose_model import DEFAULT_MODEL_DIR
from services.pose.config import SHARD_KEY

pytestmark = [
    pytest.mark.integration,
    pytest.mark.skipif(not (DEFAULT_MODEL_DIR / "model.onnx").is_file(), reason="no shipped pose model"),
]

PAST, FUTURE, HOP = 20, 5, 4
DT = 16_666_667  # 60 Hz


def _motion(T, seed):
    from imocap.core import rotations as rot

    rng = np.random.default_rng(seed)
    t = np.arange(T)[:, None, None] / 60.0
    return rot.from_rotvec(
        rng.uniform(0.2, 0.8, (1, 6, 3)) * np.sin(2 * np.pi * 0.5 * t + rng.uniform(0, 6, (1, 6, 3)))
    )


def _serve(processes, router, *extra):
    p = processes.start(
        "pose",
        "pose", "serve", "--router", router.endpoint, "--samples", "2", "--hop", str(HOP),
        "--past", str(PAST), "--future", str(FUTURE), "--idle", "1.0", *extra,
    )  # fmt: skip
    p.wait_for(r"^pose: shard", timeout=60)
    return p


def _publish(session, subject, T, seed, t0=0, per_message=1, stale=None, mag_disturbed=None, pace=False):
    pub = declare_lossless_publisher(session, keys.segments(subject))
    time.sleep(0.3)  # let the service's subscriber see the publisher
    q = _motion(T, seed)
    for a in range(0, T, per_message):
        b = min(T, a + per_message)
        seg = codec.Segments(
            subject=subject,
            segments=["left_elbow", "right_elbow", "left_knee", "right_knee", "head", "pelvis"],
            sensors=list(SENSOR_NAMES),
            t_ns=t0 + np.arange(a, b) * DT,
            q_world_from_segment=q[a:b],
            sigma=np.full((b - a, 6), 0.01),
            stale=np.zeros((b - a, 6), bool) if stale is None else stale[a:b],
            mag_disturbed=None if mag_disturbed is None else mag_disturbed[a:b],
        )
        pub.put(codec.encode(seg))
        if pace:
            time.sleep((b - a) / 60.0)  # real time, as anatomy sends
    return pub


def _poses(col, subject):
    return col.snapshot().get(keys.pose(subject), [])


def test_every_segment_frame_gives_one_pose_frame_and_garbage_is_skipped(router, processes, bus_session, collector):
    svc = _serve(processes, router)
    col = collector("mocap/**/pose")
    # garbage first: not protobuf, a wrong shape, a frame without the head sensor
    bus_session.put(keys.segments("demo/bad"), b"\xff\x00not a protobuf")
    wrong = codec.SegmentFrames(subject="demo/bad", segments=["pelvis"], t_ns=[1, 2], q_world_from_segment=[1.0, 0, 0])
    bus_session.put(keys.segments("demo/bad"), wrong.SerializeToString())
    five = codec.Segments("demo/bad", ["pelvis"] * 5, np.array([1]), np.tile([1.0, 0, 0, 0], (1, 5, 1)),
                          sensors=list(SENSOR_NAMES[:5]))  # fmt: skip
    bus_session.put(keys.segments("demo/bad"), codec.encode(five))
    stale = np.zeros((90, 6), bool)
    stale[40:43, 4] = True
    pubs = [
        _publish(bus_session, "demo/s01", 90, seed=1, stale=stale),
        _publish(bus_session, "demo/s02", 67, seed=2, per_message=5, t0=10**12),
    ]
    # both subjects go quiet: after --idle 1 s their last FUTURE frames are flushed too
    assert col.wait(lambda c: len(_poses(c, "demo/s01")) >= 90 and len(_poses(c, "demo/s02")) >= 67, timeout=30)
    time.sleep(0.5)
    for subject, T, t0 in (("demo/s01", 90, 0), ("demo/s02", 67, 10**12)):
        got = _poses(col, subject)
        assert [p.t_ns for p in got] == (t0 + np.arange(T) * DT).tolist()  # each frame once, in order
        p = got[50]
        assert p.joint_rotvec.shape == (24, 3) and p.sigma_epistemic.shape == (24, 3)
        assert p.model_id and p.mode in ("full", "degraded") and p.latency_ns > 0
        assert np.all(p.sigma_epistemic[1] > 0)  # M = 2 passes differ
        warm = [bool(g.flags & PoseFlag.WARMING_UP) for g in got]
        assert warm == [i < PAST - 1 or i >= T - FUTURE for i in range(T)]
    missing = [i for i, g in enumerate(_poses(col, "demo/s01")) if g.flags & PoseFlag.SENSOR_MISSING]
    assert missing == [40, 41, 42]
    assert _poses(col, "demo/bad") == [] and not col.errors and col.misses == 0
    status = collector("imocap/status/pose/**", lossless=False)
    assert status.wait(lambda c: any(m.counters.get("frames_published", 0) >= 157 for ms in c.snapshot().values()
                                     for m in ms), timeout=5)  # fmt: skip
    last = [m for ms in status.snapshot().values() for m in ms][-1]
    assert last.counters["messages_bad"] == 3 and last.counters["frames_in"] == 157
    assert last.counters["subjects_seen"] == 2 and last.counters["frames_published"] == 157
    svc.wait_for(r"undecodable message on mocap/demo/bad/segments", timeout=5)
    svc.wait_for(r"segments of demo/bad skipped .*pelvis", timeout=5)
    svc.wait_for(r"subject demo/s01 gone", timeout=5)
    # the subject comes back: a new stream, warming up again, every frame once more
    pubs.append(_publish(bus_session, "demo/s01", 30, seed=3, t0=10**13))
    assert col.wait(lambda c: len(_poses(c, "demo/s01")) >= 120, timeout=20)
    time.sleep(0.3)
    again = _poses(col, "demo/s01")[90:]
    assert [p.t_ns for p in again] == (10**13 + np.arange(30) * DT).tolist()
    assert svc.terminate() == 0


def test_two_replicas_split_the_subjects_and_serve_each_once(router, processes, bus_session, collector):
    reps = [_serve(processes, router, "--shard", f"{i}/2", "--instance", f"pose{i}") for i in range(2)]
    col = collector("mocap/**/pose")
    by_shard = [[s for s in (f"demo/p{i}" for i in range(40)) if shard_of(s, SHARD_KEY, 2) == k][:3] for k in (0, 1)]
    subjects = by_shard[0] + by_shard[1]  # three subjects for each replica
    pubs = [_publish(bus_session, s, 40, seed=i) for i, s in enumerate(subjects)]
    assert col.wait(lambda c: all(len(_poses(c, s)) >= 40 for s in subjects), timeout=40)
    time.sleep(0.5)
    snap = col.snapshot()
    for s in subjects:
        assert [p.t_ns for p in snap[keys.pose(s)]] == (np.arange(40) * DT).tolist()
        assert len(col.sources[keys.pose(s)]) == 1  # one replica served it
    assert len(set().union(*(col.sources[keys.pose(s)] for s in subjects))) == 2  # and both replicas worked
    for r in reps:
        assert r.terminate() == 0
    del pubs


def test_a_subject_with_disturbed_magnetometers_switches_to_the_mag_free_model_and_back_losing_no_frame(
    router, processes, bus_session, collector, tmp_path
):
    conf = tmp_path / "pose.json5"
    mag_model = DEFAULT_MODEL_DIR.parent / "birae-3param-rate"
    conf.write_text(f'{{pose: {{mag_model: "{mag_model}", mag_enter_ms: 100, mag_leave_s: 0.5}}}}')
    svc = _serve(processes, router, "--config", str(conf))
    col = collector("mocap/**/pose")
    events = collector(keys.events("demo/m01"), lossless=False)
    T = 150
    bits = np.zeros((T, 6), bool)
    bits[30:80, SENSOR_NAMES.index("head")] = True  # 0.5–1.33 s, then clear
    bits[120:123, SENSOR_NAMES.index("left_wrist")] = True  # a 50-ms flicker after the return: no switch
    pub = _publish(bus_session, "demo/m01", T, seed=4, per_message=3, mag_disturbed=bits, pace=True)
    assert col.wait(lambda c: len(_poses(c, "demo/m01")) >= T, timeout=30), svc.output
    time.sleep(0.3)
    got = _poses(col, "demo/m01")
    assert [p.t_ns for p in got] == (np.arange(T) * DT).tolist()  # each frame once, in order, across both switches
    modes = [p.mode for p in got]
    free = [i for i, m in enumerate(modes) if m == "mag_free"]
    assert free == list(range(free[0], free[-1] + 1)) and set(modes) - {"mag_free"} == {"full"}
    # switched once held 100 ms (frame 36), back once clear 0.5 s (frame 110); the frames not yet emitted at a
    # switch (FUTURE + HOP - 1 and a message's while the service keeps up) go to the new model
    assert free[0] <= 36 and 80 <= free[-1] + 1 <= 110
    assert {got[i].model_id for i in free} == {"birae-3param-rate"} and got[0].model_id != "birae-3param-rate"
    warm = [bool(g.flags & PoseFlag.WARMING_UP) for g in got]
    assert warm == [i < PAST - 1 or i >= T - FUTURE for i in range(T)]  # the switches add no cold window
    assert events.wait(lambda c: sum(len(v) for v in c.snapshot().values()) >= 2, timeout=5)
    ev = [e for ms in events.snapshot().values() for e in ms]
    assert [e.labels["mode"] for e in ev] == ["mag_free", "full"]
    assert all(e.kind == codec.Event.MODE_SWITCHED for e in ev)
    assert svc.terminate() == 0
    del pub
