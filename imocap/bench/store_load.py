"""Synthetic bus load of N subjects, published losslessly: what the store benchmark and tests archive.

Per subject, on hub time: 6 sensors × raw (ImuBatch) and orientation (OrientationBatch) at
``imu_hz`` in batches of ``batch`` samples, and SegmentFrames, JointAngles and PoseFrame at
``body_hz`` (one frame a message), plus one Event a second. Every message is distinct (its hub time),
so a reader can check exactly which arrived. Runs as its own process:

    python -m imocap.bench.store_load --router tcp/127.0.0.1:7447 --subjects 50 --seconds 30 --report out.json

The report (JSON) has, per key, the hub time of every published message (``--report``), the
messages/s and bytes/s achieved, and the process CPU time.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import signal
import sys
import threading
import time

import numpy as np

SENSORS = ("left_wrist", "right_wrist", "left_lower_leg", "right_lower_leg", "head", "pelvis")
JOINTS = ("left_knee", "right_knee", "left_elbow", "right_elbow")


def _templates(subject: str, batch: int):
    """One protobuf message per stream kind, filled with plausible values; t_ns set per message."""
    from imocap.bus.codec import LAYOUT, Event, ImuBatch, JointAngles, OrientationBatch, PoseFrame, SegmentFrames

    rng = np.random.default_rng(abs(hash(subject)) % 2**32)

    def le(values, dtype: str = "<f8") -> bytes:
        return np.asarray(values, dtype=dtype).tobytes()

    raw = ImuBatch(  # array layout 2, as ingest writes it (docs/keys.md)
        subject=subject,
        node_id=1,
        part="icm20602_mmc3416",
        calibrated=True,
        layout=LAYOUT,
        acc_le=le(rng.normal(0, 3, batch * 3)),
        gyr_le=le(rng.normal(0, 1, batch * 3)),
        mag_le=le(rng.normal(20, 5, batch * 3)),
        temp_le=le([30.0] * batch),
        status_le=le([0] * batch, "<u4"),
        seq_le=le(range(batch), "<u8"),
    )
    q = rng.normal(0, 1, (batch, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    ori = OrientationBatch(  # array layout 2, as fusion writes it
        subject=subject,
        filter="ekf2/1",
        layout=LAYOUT,
        q_world_from_sensor_le=le(q),
        cov_le=le(np.tile(np.eye(3).ravel() * 1e-3, batch)),
        gyr_bias_le=le([0.001] * (3 * batch)),
        flags_le=le([0] * batch, "<u4"),
    )
    seg = SegmentFrames(
        subject=subject,
        segments=["left_wrist", "right_wrist", "left_knee", "right_knee", "head", "pelvis"],
        sensors=list(SENSORS),
        q_world_from_segment=q[:1].repeat(6, 0).ravel().tolist(),
        sigma=[0.02] * 6,
        stale=[False] * 6,
        calibration="static@0",
    )
    jnt = JointAngles(
        subject=subject,
        joints=list(JOINTS),
        sequences=["ZXY"] * len(JOINTS),
        convention="ISB",
        angles=rng.normal(0, 0.3, len(JOINTS) * 3).tolist(),
        sigma=[0.05] * (len(JOINTS) * 3),
    )
    pose = PoseFrame(
        subject=subject,
        joint_rotvec=rng.normal(0, 0.2, 72).tolist(),
        sigma_aleatoric=[0.05] * 72,
        sigma_epistemic=[0.03] * 72,
        mode="full",
        model_id="birae-6param/bench",
    )
    ev = Event(subject=subject, kind=Event.DRIFT_CORRECTION_APPLIED, message="bench event", source="bench/0")
    return raw, ori, seg, jnt, pose, ev


def run(
    router: str,
    subjects: list[str],
    seconds: float,
    *,
    imu_hz: float = 100.0,
    batch: int = 10,
    body_hz: float = 60.0,
    cache: int = 10_000,
    t0_ns: int = 1_000_000_000,
    stop: threading.Event | None = None,
    keep_times: bool = True,
    linger_s: float = 0.0,
    on_done=None,
) -> dict:
    """Publish for ``seconds`` (or until ``stop``); returns the report (see the module docstring).

    on_done(report) is called when the publishing ends, before the publishers linger ``linger_s`` (or
    until ``stop``) with their caches up. A reader that fell behind relies on those caches: in two bench
    runs whose publishers exited at once while the store was behind, 1115 and 2677 messages never reached
    it; with the publishers kept up until it caught up, none were lost in any run."""
    from imocap.bus import keys
    from imocap.bus.config import BusConfig
    from imocap.bus.lossless import declare_lossless_publisher
    from imocap.bus.session import open_session

    stop = stop or threading.Event()
    session = open_session(BusConfig(connect=(router,), open_timeout_s=20.0), who="store-load")
    streams = []  # (period_ns, next_t, key, template, kind, publisher)
    imu_period = int(round(batch * 1e9 / imu_hz))
    body_period = int(round(1e9 / body_hz))
    sample_dt = int(round(1e9 / imu_hz))
    for s in subjects:
        raw, ori, seg, jnt, pose, ev = _templates(s, batch)
        for sensor in SENSORS:
            for key, tmpl, kind in ((keys.imu_raw(s, sensor), raw, "raw"), (keys.imu_orientation(s, sensor), ori, "o")):
                m = type(tmpl)()
                m.CopyFrom(tmpl)
                m.sensor = sensor
                streams.append([imu_period, t0_ns, key, m, kind])
        for key, tmpl, kind in ((keys.segments(s), seg, "b"), (keys.joints(s), jnt, "b"), (keys.pose(s), pose, "p")):
            streams.append([body_period, t0_ns, key, tmpl, kind])
        streams.append([1_000_000_000, t0_ns, keys.events(s), ev, "e"])
    pubs = {st[2]: declare_lossless_publisher(session, st[2], cache_samples=cache) for st in streams}
    times: dict[str, list[int]] = {st[2]: [] for st in streams}
    counts: dict[str, int] = {st[2]: 0 for st in streams}
    n_msgs = n_bytes = 0
    c0 = resource.getrusage(resource.RUSAGE_SELF)
    wall0 = time.monotonic()
    wall0_unix = time.time()
    hub0 = t0_ns
    try:
        while not stop.is_set():
            elapsed = time.monotonic() - wall0
            if elapsed >= seconds:
                break
            hub_now = hub0 + int(elapsed * 1e9)
            for st in streams:
                period, t, key, m, kind = st
                while t <= hub_now:
                    if kind in ("raw", "o"):
                        m.t_ns_le = np.arange(t, t + batch * sample_dt, sample_dt, dtype="<i8").tobytes()
                    elif kind == "b":
                        del m.t_ns[:]
                        m.t_ns.append(t)
                    else:
                        m.t_ns = t
                    data = m.SerializeToString()
                    pubs[key].put(data)
                    counts[key] += 1
                    if keep_times:
                        times[key].append(t)
                    n_msgs += 1
                    n_bytes += len(data)
                    t += period
                st[1] = t
            time.sleep(0.005)
        wall = time.monotonic() - wall0
        c1 = resource.getrusage(resource.RUSAGE_SELF)
        report = {
            "subjects": subjects,
            "seconds": wall,
            "wall0_unix": wall0_unix,
            "t0_ns": t0_ns,
            "messages": n_msgs,
            "bytes": n_bytes,
            "messages_per_s": n_msgs / max(wall, 1e-9),
            "mb_per_s": n_bytes / max(wall, 1e-9) / 1e6,
            "cpu_s": (c1.ru_utime + c1.ru_stime) - (c0.ru_utime + c0.ru_stime),
            "times": times if keep_times else {},
            "counts": counts,
        }
        if on_done is not None:
            on_done(report)
        if linger_s:
            stop.wait(linger_s)  # keep the caches up for a late subscriber
    finally:
        for p in pubs.values():
            try:
                p.undeclare()
            except Exception:  # noqa: BLE001
                pass
        session.close()
    return report


def _write_report(path: str | None, rep: dict) -> None:
    print(f"store-load: published {rep['messages']} message(s)", flush=True)
    if path:
        tmp = path + ".tmp"
        with open(tmp, "w") as f:
            json.dump(rep, f)
        os.replace(tmp, path)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--router", required=True)
    ap.add_argument("--subjects", default="1", help="a number N (bench/s00..) or comma-separated subject ids")
    ap.add_argument("--site", default="bench")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--imu-hz", type=float, default=100.0)
    ap.add_argument("--batch", type=int, default=10)
    ap.add_argument("--body-hz", type=float, default=60.0)
    ap.add_argument("--cache", type=int, default=10_000)
    ap.add_argument("--t0-ns", type=int, default=1_000_000_000)
    ap.add_argument("--linger-s", type=float, default=0.0, help="keep the publishers (and caches) this long after")
    ap.add_argument("--report", default=None)
    ap.add_argument("--counts-only", action="store_true", help="report message counts per key, not every time")
    a = ap.parse_args(argv)
    subs = [f"{a.site}/s{i:02d}" for i in range(int(a.subjects))] if a.subjects.isdigit() else a.subjects.split(",")
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    print(f"store-load: publishing {len(subs)} subject(s) for {a.seconds:g} s", flush=True)
    # (the first message goes out once every publisher is declared: the line above comes first)
    rep = run(
        a.router,
        subs,
        a.seconds,
        imu_hz=a.imu_hz,
        batch=a.batch,
        body_hz=a.body_hz,
        cache=a.cache,
        t0_ns=a.t0_ns,
        stop=stop,
        keep_times=a.report is not None and not a.counts_only,
        linger_s=a.linger_s,
        on_done=lambda rep: _write_report(a.report, rep),
    )
    print(
        f"store-load: done, {rep['messages']} message(s), {rep['messages_per_s']:.0f} msg/s, "
        f"{rep['mb_per_s']:.2f} MB/s, CPU {rep['cpu_s']:.1f} s",
        flush=True,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
