"""The store service end to end: a real router, a real store process, a real lossless publisher process
(imocap.bench.store_load, every message distinct by hub time), files read back with the mcap library."""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
from conftest import Proc

pytestmark = pytest.mark.integration

SUBJECT = "clinic/p01"
FLUSH_S = 0.5


def start_load(processes, router, report: Path, seconds: float, *extra: str, subjects: str = SUBJECT) -> Proc:
    argv = [sys.executable, "-m", "imocap.bench.store_load", "--router", router.endpoint, "--subjects", subjects]
    argv += ["--seconds", f"{seconds:g}", "--report", str(report), *extra]
    p = Proc("store-load", argv)
    processes.started.append(p)
    p.wait_for("store-load: publishing", timeout=30)
    return p


def start_store(processes, router, folder: Path, *extra: str) -> Proc:
    p = processes.start(
        "store", "store", "serve", "--dir", str(folder), "--router", router.endpoint, "--flush-s", f"{FLUSH_S}", *extra
    )
    p.wait_for("store: recording", timeout=30)
    return p


def published(report: Path) -> dict[str, list[int]]:
    return json.loads(report.read_text())["times"]


def wait_file(path: Path, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while not path.exists():
        assert time.monotonic() < deadline, f"{path} never appeared"
        time.sleep(0.1)


def stored(folder: Path) -> tuple[dict[str, list[int]], list]:
    """Every message of every recording under ``folder``, decoded by the schemas in the files: log times by
    topic, and (topic, schema name, decoded message, publish_time) for checks."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    times: dict[str, list[int]] = {}
    rows = []
    for f in sorted(folder.rglob("*.mcap")):
        factory = DecoderFactory()  # it caches decoders by schema id, which is per file
        with open(f, "rb") as fh:
            r = make_reader(fh)
            assert r.get_summary() is not None, f"{f} has no summary"
            for schema, ch, m in r.iter_messages(log_time_order=True):
                if ch.message_encoding == "json":  # the derived Foxglove skeleton channel
                    dec = json.loads(m.data)
                else:
                    dec = factory.decoder_for(ch.message_encoding, schema)(m.data)
                    times.setdefault(ch.topic, []).append(m.log_time)
                rows.append((ch.topic, schema.name, dec, m.publish_time, m.log_time))
    return times, rows


def test_every_message_type_round_trips_through_mcap(router, processes, tmp_path):
    from mcap.reader import make_reader

    rec = tmp_path / "rec"
    store = start_store(processes, router, rec, "--keys", "mocap/**,imocap/status/**")
    t_start = time.time_ns()
    load = start_load(processes, router, tmp_path / "pub.json", 2.0)
    assert load.wait(30) == 0
    time.sleep(1.5)  # the last messages arrive and are flushed
    assert store.terminate() == 0
    pub = published(tmp_path / "pub.json")
    times, rows = stored(rec)
    for key, ts in pub.items():
        assert sorted(times.get(key, [])) == sorted(ts), key  # log time = hub time, every message, once
    kinds = {name for _, name, *_ in rows}
    skeleton = [(m, lt) for t, n, m, _, lt in rows if t == f"foxglove/{SUBJECT}/skeleton"]
    assert {n for t, n, *_ in rows if t.startswith("foxglove/")} == {"foxglove.FrameTransforms"}
    assert 35 <= len(skeleton) <= 41  # 2 s of poses at 20 Hz
    m, lt = skeleton[0]
    assert len(m["transforms"]) == 25 and m["transforms"][1]["child_frame_id"] == f"{SUBJECT}/pelvis"
    assert m["transforms"][1]["timestamp"] == {"sec": lt // 10**9, "nsec": lt % 10**9}
    assert kinds - {"foxglove.FrameTransforms"} == {
        "imocap.v1.ImuBatch",
        "imocap.v1.OrientationBatch",
        "imocap.v1.SegmentFrames",
        "imocap.v1.JointAngles",
        "imocap.v1.PoseFrame",
        "imocap.v1.Event",
        "imocap.v1.Status",
    }
    for _topic, name, msg, pt, lt in rows:
        assert t_start <= pt <= time.time_ns(), "publish time is the receive time"
        if name == "imocap.v1.ImuBatch":
            # array layout 2: packed little-endian bytes, the embedded schema describes them (docs/keys.md)
            assert msg.layout == 2 and len(msg.t_ns_le) == 10 * 8 and len(msg.acc_le) == 30 * 8
            assert int.from_bytes(msg.t_ns_le[:8], "little", signed=True) == lt
        if name == "imocap.v1.PoseFrame":
            assert msg.subject == SUBJECT and len(msg.sigma_epistemic) == 72 and msg.t_ns == lt
    status = [m for t, n, m, *_ in rows if n == "imocap.v1.Status"]
    assert any(s.service == "store" for s in status)
    f = next((rec / "clinic" / "p01").glob("*.mcap"))
    with open(f, "rb") as fh:
        r = make_reader(fh)
        s = r.get_summary()
        assert s.chunk_indexes and all(c.compression == "zstd" for c in s.chunk_indexes)
        md = {m.name: dict(m.metadata) for m in r.iter_metadata()}
    assert md["imocap"]["subject"] == SUBJECT and md["imocap"]["software"].startswith("imocap ")
    assert md["imocap.calibration"]["id"] == "static@0"
    assert len({t for t in times if t.startswith(f"mocap/{SUBJECT}/")}) == 6 * 2 + 4  # one channel per key


def test_kill_9_loses_at_most_the_flush_bound_and_the_file_is_recovered(router, processes, tmp_path):
    rec = tmp_path / "rec"
    store = start_store(processes, router, rec)
    report = tmp_path / "pub.json"
    load = start_load(processes, router, report, 4.0)
    time.sleep(2.5)
    killed_at = time.time()
    os.kill(store.proc.pid, signal.SIGKILL)
    store.wait(10)
    assert load.wait(30) == 0  # the publishers are gone: their caches cannot fill the gap
    files = list(rec.rglob("*.mcap"))
    from imocap.core.store.mcap_file import is_complete

    assert files and not any(is_complete(f) for f in files), "the killed store left its file unfinished"
    again = start_store(processes, router, rec)
    again.wait_for("store: recovered", timeout=10)
    assert again.terminate() == 0
    times, _ = stored(rec)  # every file reads, with a summary
    rep = json.loads(report.read_text())
    kill_hub = rep["t0_ns"] + int((killed_at - rep["wall0_unix"]) * 1e9)
    bound_ns = int((FLUSH_S + 0.3) * 1e9)  # flush period + a write tick + delivery and scheduling slack
    lost_early, lost, n_before = [], 0, 0
    for key, ts in rep["times"].items():
        have = Counter(times.get(key, []))
        assert all(c == 1 for c in have.values()), f"{key}: duplicates"
        for t in ts:
            if t < kill_hub:
                n_before += 1
                if t not in have:
                    lost += 1
                    if t < kill_hub - bound_ns:
                        lost_early.append((key, t))
        assert set(have) <= set(ts)
    assert n_before > 500
    assert lost_early == [], f"lost messages older than the {bound_ns / 1e9:g} s bound: {lost_early[:5]}"
    assert 0 < lost  # something was in flight: the test did kill mid-write


def test_store_restart_while_publishers_run_loses_no_message(router, processes, tmp_path):
    rec = tmp_path / "rec"
    store = start_store(processes, router, rec)
    report = tmp_path / "pub.json"
    load = start_load(processes, router, report, 6.0, "--linger-s", "4")
    time.sleep(2.0)
    os.kill(store.proc.pid, signal.SIGKILL)
    store.wait(10)
    time.sleep(1.0)  # publishing goes on with no store
    again = start_store(processes, router, rec)
    wait_file(report, timeout=30)  # written after the publishing (the caches linger 4 s more)
    time.sleep(2.0)
    assert again.terminate() == 0
    assert load.wait(30) == 0
    times, _ = stored(rec)
    for key, ts in published(report).items():
        assert Counter(times.get(key, [])) == Counter(ts), key  # each message exactly once


def test_history_query_returns_exactly_the_stored_range(router, processes, tmp_path, bus_session):
    from imocap.bus.codec import decode
    from services.store.history import query_history

    rec = tmp_path / "rec"
    start_store(processes, router, rec)
    report = tmp_path / "pub.json"
    load = start_load(processes, router, report, 3.0)
    assert load.wait(30) == 0
    time.sleep(1.0)
    pub = published(report)
    t0 = json.loads(report.read_text())["t0_ns"]
    lo, hi = t0 + 1_000_000_000, t0 + 2_000_000_000
    want = sorted(t for k, ts in pub.items() if k.endswith("/pose") for t in ts if lo <= t < hi)
    rep = query_history(bus_session, SUBJECT, from_ns=lo, to_ns=hi, keyexpr=f"mocap/{SUBJECT}/pose")
    assert not rep.errors and rep.more is None
    got = [it.log_time for it in rep.items]
    assert got == want and len(got) == 60  # 60 Hz for 1 s, in time order, from the open file
    assert all(decode(it.topic, it.data).t_ns == it.log_time for it in rep.items)

    everything = sorted(t for ts in pub.values() for t in ts if lo <= t < hi)
    rep = query_history(bus_session, SUBJECT, from_ns=lo, to_ns=hi)
    assert [it.log_time for it in rep.items] == everything  # every kind, time order

    page = query_history(bus_session, SUBJECT, from_ns=lo, to_ns=hi, limit=100)
    assert len(page.items) == 100 and page.more is not None
    rest = query_history(bus_session, SUBJECT, from_ns=page.more["next_from"], to_ns=hi, skip=page.more["skip"])
    paged = [(it.topic, it.log_time) for it in page.items + rest.items]
    assert sorted(paged) == sorted((it.topic, it.log_time) for it in rep.items)

    listing = query_history(bus_session, SUBJECT, list_sessions=True)
    assert listing.sessions and listing.sessions[0]["active"] and listing.sessions[0]["file"].endswith(".mcap")


def test_unwritable_folder_is_reported_and_writing_resumes(router, processes, tmp_path, bus_session):
    from imocap.bus.codec import Status

    blocker = tmp_path / "blocker"
    blocker.write_text("a file where the recordings folder should be")
    rec = blocker / "rec"
    statuses: list = []
    sub = bus_session.declare_subscriber("imocap/status/store/**", lambda s: statuses.append(s.payload.to_bytes()))
    store = start_store(processes, router, rec)
    deadline = time.monotonic() + 10
    bad = None
    while bad is None and time.monotonic() < deadline:
        for b in list(statuses):
            st = Status.FromString(b)
            if st.state == Status.DEGRADED and any("cannot use the recordings folder" in e for e in st.recent_errors):
                bad = st
        time.sleep(0.1)
    assert bad is not None, "the status never said the folder is unusable"
    assert "Not a directory" in " ".join(bad.recent_errors) and bad.info["disk"].startswith("refused")
    report = tmp_path / "pub.json"
    load = start_load(processes, router, report, 3.0)
    time.sleep(1.5)
    blocker.unlink()  # the disk allows again
    assert load.wait(30) == 0
    store.wait_for("store: writing again", timeout=10)
    time.sleep(1.5)
    assert store.terminate() == 0
    sub.undeclare()
    times, _ = stored(rec)
    for key, ts in published(report).items():
        assert Counter(times.get(key, [])) == Counter(ts), key  # held in memory, then written


def test_files_rotate_by_duration_and_every_part_is_complete(router, processes, tmp_path):
    from imocap.core.store.mcap_file import file_metadata, is_complete

    rec = tmp_path / "rec"
    store = start_store(processes, router, rec, "--max-file-s", "1")
    report = tmp_path / "pub.json"
    load = start_load(processes, router, report, 3.5)
    assert load.wait(30) == 0
    time.sleep(1.0)
    assert store.terminate() == 0
    files = sorted((rec / "clinic" / "p01").glob("*.mcap"))
    assert len(files) >= 3 and all(is_complete(f) for f in files)
    parts = [int(file_metadata(f)["imocap"]["part"]) for f in files]
    assert parts == list(range(len(files)))  # one session, numbered parts
    times, _ = stored(rec)
    for key, ts in published(report).items():
        assert Counter(times.get(key, [])) == Counter(ts), key


def test_replay_republishes_a_recording_with_its_timing(router, processes, tmp_path):
    rec, again = tmp_path / "rec", tmp_path / "again"
    store = start_store(processes, router, rec)
    load = start_load(processes, router, tmp_path / "pub.json", 2.0)
    assert load.wait(30) == 0
    time.sleep(1.0)
    assert store.terminate() == 0
    original, _ = stored(rec)
    f = next((rec / "clinic" / "p01").glob("*.mcap"))
    store2 = start_store(processes, router, again)
    t0 = time.monotonic()
    rp = processes.start(
        "replay", "replay", str(f), "--speed", "2", "--as-subject", "clinic/p02", "--router", router.endpoint
    )
    assert rp.wait(30) == 0
    took = time.monotonic() - t0
    rp.wait_for(r"replay: \d+ message\(s\) published")
    time.sleep(1.0)
    assert store2.terminate() == 0
    replayed, _ = stored(again)
    assert {k.replace("clinic/p02", "clinic/p01"): sorted(v) for k, v in replayed.items() if "/p02/" in k} == {
        k: sorted(v) for k, v in original.items() if k.startswith("mocap/")
    }
    assert 1.0 <= took <= 8.0  # 2 s of hub time at speed 2, plus start-up and the 2 s linger


def test_cli_errors_say_what_to_fix(processes, tmp_path):
    p = processes.start("export", "export", str(tmp_path / "none.mcap"), "--format", "csv", "--out", str(tmp_path))
    assert p.wait(30) == 2 and "no such file" in p.output and "Traceback" not in p.output
    (tmp_path / "x.mcap").write_bytes(b"not an mcap")
    p = processes.start("export", "export", str(tmp_path / "x.mcap"), "--format", "xls", "--out", str(tmp_path))
    assert p.wait(30) == 2 and "choose csv, bvh or mot" in p.output
    p = processes.start("replay", "replay", str(tmp_path / "x.mcap"), "--speed", "0")
    assert p.wait(30) == 2 and "--speed must be > 0" in p.output
    p = processes.start("info", "store", "info", str(tmp_path / "x.mcap"))
    assert p.wait(30) == 0 and "incomplete" in p.output


def test_a_disk_that_refuses_mid_file_loses_nothing_and_leaves_no_corrupt_file(router, processes, tmp_path):
    """The disk refuses writes while a file is being written (a file size limit stands in for a full disk:
    every write past 20 kB fails with EFBIG); the status says so, messages wait in memory, and when the
    limit is lifted everything is written and every file, the interrupted one included, is valid."""
    import resource
    import shlex

    from imocap.cli._proc import command_argv
    from imocap.core.store.mcap_file import is_complete

    rec = tmp_path / "rec"
    argv = command_argv("store", "serve", "--dir", str(rec), "--router", router.endpoint, "--flush-s", f"{FLUSH_S}")
    inner = " ".join(shlex.quote(a) for a in argv)
    store = Proc("store", ["bash", "-c", f"trap '' XFSZ; ulimit -S -f 20; exec {inner}"])
    processes.started.append(store)
    store.wait_for("store: recording", timeout=30)
    report = tmp_path / "pub.json"
    load = start_load(processes, router, report, 4.0, "--linger-s", "10", subjects="clinic/p01,clinic/p02")
    store.wait_for("File too large", timeout=20)  # the refusal is said, with what to do
    time.sleep(1.0)
    hard = resource.RLIM_INFINITY
    resource.prlimit(store.proc.pid, resource.RLIMIT_FSIZE, (hard, hard))  # space is back
    wait_file(report, timeout=30)
    store.wait_for("store: writing again", timeout=15)
    time.sleep(1.5)
    assert store.terminate() == 0
    load.terminate()
    files = list(rec.rglob("*.mcap"))
    assert len(files) >= 4 and all(is_complete(f) for f in files)  # the interrupted files were recovered
    times, _ = stored(rec)
    for key, ts in published(report).items():
        assert Counter(times.get(key, [])) == Counter(ts), key
