"""The anatomy service as a process behind a real router: it calibrates itself from the subject's first
still I-pose, publishes 60-Hz segment frames that match the segments' true orientations, keeps the
calibration across a restart, and survives garbage.

The test plays the part of fusion: it publishes OrientationBatch messages of six sensors mounted with
random rotations up to 30° (the synthetic recording's true sensor orientations, 100 Hz), so what is
checked is the anatomy stage alone.
"""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from imocap.bus import keys
from imocap.bus.codec import Orientations, encode_orientation
from imocap.bus.lossless import declare_lossless_publisher
from imocap.core import rotations as rot
from imocap.core.anatomy.mag_flags import mag_disturbed_on_grid
from imocap.core.body.sites import DEFAULT_SITES
from imocap.core.fusion.flags import Flag

pytestmark = pytest.mark.integration

SUBJECT = "clinic/p07"
RATE = 100.0
SECONDS = 14.0
BATCH = 10  # samples per message, as fusion sends them
#: s after the start during which fusion "flags" the head's magnetometer disturbed (after the I-pose)
HEAD_DISTURBED_S = (5.5, 6.5)


def mounted_recording(seed: int = 3):
    """clinic_session (5 s I-pose, then motion) with every sensor mounted 10–30° off, ideal signals.

    The pelvis strap is tilted only (axis horizontal in the I-pose): its rotation about vertical cannot be
    told from the subject's heading in a static calibration (imocap.core.anatomy.calibration), and would
    turn every segment's frame by the same angle."""
    from imocap.core.sim import synthesize_recording

    rng = np.random.default_rng(seed)
    sites = []
    for s in DEFAULT_SITES:
        axis = rng.normal(size=3)
        if s.name == "pelvis":
            axis[1] = 0.0  # SMPL y: up in the I-pose
        axis /= np.linalg.norm(axis)
        sites.append(s.mounted(q_segment_from_sensor=rot.from_rotvec(axis * np.radians(rng.uniform(10, 30)))))
    return synthesize_recording("clinic_session", SECONDS, RATE, seed=seed, errors=False, sites=tuple(sites))


def fusion_flags(rec) -> np.ndarray:
    """[T, S] uint32: the head's field rejected in HEAD_DISTURBED_S (MAG_DISTURBED | HEADING_GYRO_ONLY), and
    down-weighted only (MAG_DISTURBED: no disturbance for the pose) on the pelvis throughout."""
    flags = np.zeros(rec.t_ns.shape + (len(rec.sensors),), np.uint32)
    s = (rec.t_ns - rec.t_ns[0]) * 1e-9
    head = list(rec.sensors).index("head")
    flags[(s >= HEAD_DISTURBED_S[0]) & (s < HEAD_DISTURBED_S[1]), head] = Flag.MAG_DISTURBED | Flag.HEADING_GYRO_ONLY
    flags[:, list(rec.sensors).index("pelvis")] = Flag.MAG_DISTURBED
    return flags


def publish(session, rec, start: int, stop: int) -> None:
    pubs = {s: declare_lossless_publisher(session, keys.imu_orientation(SUBJECT, s)) for s in rec.sensors}
    flags = fusion_flags(rec)
    time.sleep(0.5)  # let the publishers be matched
    for i in range(start, stop, BATCH):
        j = min(i + BATCH, stop)
        for k, s in enumerate(rec.sensors):
            o = Orientations(
                subject=SUBJECT,
                sensor=s,
                t_ns=rec.t_ns[i:j],
                q_world_from_sensor=rec.q_world_from_sensor[i:j, k],
                cov=np.tile(np.eye(3) * 1e-4, (j - i, 1, 1)),
                flags=flags[i:j, k],
                rx_ns=np.full(j - i, time.time_ns()),
            )
            pubs[s].put(encode_orientation(o))
        time.sleep(BATCH / RATE / 4)  # four times real time
    time.sleep(0.5)
    for p in pubs.values():
        p.undeclare()


def frames(msgs):
    t = np.concatenate([m.t_ns for m in msgs])
    q = np.concatenate([m.q_world_from_segment for m in msgs])
    stale = np.concatenate([m.stale for m in msgs])
    return t, q, stale


def truth_at(rec, t_ns):
    """True segment orientations at the frame times (nearest sample: frames lie on the 100-Hz grid's 60-Hz subset
    within 5 ms; the error this adds is below the bound's margin)."""
    i = np.clip(np.searchsorted(rec.t_ns, t_ns), 0, len(rec.t_ns) - 1)
    return rec.extras["truth_q_world_from_segment"][i]


def start_anatomy(processes, router, state_dir, name="anatomy"):
    p = processes.start(name, "anatomy", "serve", "--router", router.endpoint, "--state-dir", str(state_dir))
    p.wait_for("anatomy: shard")
    return p


def test_service_calibrates_from_the_i_pose_and_tracks_segments_across_a_restart(
    router, processes, bus_session, collector, tmp_path
):
    rec = mounted_recording()
    seg = collector(keys.segments(SUBJECT))
    events = collector(keys.events(SUBJECT), lossless=False)
    anatomy = start_anatomy(processes, router, tmp_path / "state")
    half = len(rec.t_ns) // 2
    publish(bus_session, rec, 0, half)
    assert seg.wait(lambda c: c.n_samples() > 0, 10.0), anatomy.output()
    ev = [e for ms in events.snapshot().values() for e in ms]
    assert any("calibration accepted" in e.message for e in ev), [e.message for e in ev]
    stored = list((tmp_path / "state").glob("*.json"))
    assert [p.name for p in stored] == ["clinic__p07.json"]

    msgs = seg.snapshot()[keys.segments(SUBJECT)]
    t, q, stale = frames(msgs)
    assert set(np.diff(t).tolist()) == {round(1e9 / 60)}  # one frame per grid step, none twice, none left out
    # fusion's MAG_DISTURBED reaches the segments: the head's frames in the window, sample and hold
    disturbed = np.concatenate([m.mag_disturbed for m in msgs])
    assert np.array_equal(disturbed, mag_disturbed_on_grid(rec.t_ns, fusion_flags(rec), t))
    assert 50 <= disturbed.sum() <= 70 and disturbed.sum() == disturbed[:, list(msgs[0].sensors).index("head")].sum()
    err = np.degrees(rot.angle_between(q, truth_at(rec, t)))
    moving = t > rec.t_ns[0] + 6e9
    assert np.median(err[moving]) < 2.0, np.median(err[moving], axis=0)

    # restart: the stored calibration is used at once, no new I-pose needed
    assert anatomy.terminate() == 0
    n_before = seg.n_samples()
    anatomy = start_anatomy(processes, router, tmp_path / "state", "anatomy-2")
    publish(bus_session, rec, half, len(rec.t_ns))
    assert seg.wait(lambda c: c.n_samples() > n_before, 10.0), anatomy.output()
    assert "restored" in anatomy.output
    t2, q2, _ = frames(seg.snapshot()[keys.segments(SUBJECT)])
    late = t2 > rec.t_ns[half]
    err2 = np.degrees(rot.angle_between(q2[late], truth_at(rec, t2[late])))
    assert np.median(err2) < 2.0


def test_guided_calibration_over_the_queryable_and_garbage_is_survived(router, processes, bus_session, tmp_path):
    anatomy = processes.start(
        "anatomy", "anatomy", "serve", "--router", router.endpoint, "--state-dir", "none", "--no-auto-calibrate"
    )
    anatomy.wait_for("anatomy: shard")

    def ask(action: str) -> dict:
        replies = list(bus_session.get(f"{keys.anatomy_calibrate(SUBJECT)}?action={action}", timeout=20.0))
        assert len(replies) == 1, f"{action}: {len(replies)} replies\n{anatomy.output}"
        return json.loads(replies[0].ok.payload.to_bytes())

    # the queryable is declared before the ready line, but the router may learn of it a moment later: until it
    # does a query finds nobody and ends at once with no reply (seen in CI with two test workers)
    deadline = time.monotonic() + 20.0
    while not list(bus_session.get(f"{keys.anatomy_calibrate(SUBJECT)}?action=status", timeout=5.0)):
        assert time.monotonic() < deadline, f"the calibrate queryable never answered\n{anatomy.output}"
        time.sleep(0.2)
    # garbage only now: a put before the router knows anatomy's subscription (declared before the queryable) is
    # simply not delivered (seen in CI: no 'unreadable orientation' within 20 s)
    bus_session.put(keys.imu_orientation(SUBJECT, "pelvis"), b"\x00garbage\xff")
    assert ask("status")["state"] == "idle"
    assert "error" in ask("accept")  # nothing to accept: a sentence, not a crash
    assert ask("start")["state"] == "waiting"
    got = ask("capture")
    assert got["state"] == "waiting" and "waiting for the sensor" in got["message"]
    assert ask("cancel")["state"] == "idle"
    anatomy.wait_for("unreadable orientation", timeout=20)
    assert anatomy.proc.poll() is None
