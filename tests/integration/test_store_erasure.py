"""Right to erasure on a running store: ``imocap store delete --subject`` while the store records two people;
afterwards history answers nothing of the erased one (also after a restart while the publishers still hold the
person's messages in their caches), and no recording holds any of their data (files read with the mcap library).
The same store prunes a recording past its retention age at start."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import pytest
from test_store_service import FLUSH_S, start_load, start_store

from imocap.bus.config import BusConfig
from imocap.bus.session import open_session
from services.store.history import query_history

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "core" / "store"))
from test_erasure import record  # noqa: E402 - a recording written with the store's own writer

pytestmark = pytest.mark.integration

ERASED, KEPT = "clinic/p01", "clinic/p02"


def history_count(session, subject: str) -> int:
    rep = query_history(session, subject, timeout=10.0)
    assert not rep.errors, rep.errors
    return len(rep.items)


def recorded_subjects(folder) -> set[str]:
    """Every topic of every recording, and whether a payload or metadata record names the erased person."""
    from mcap.reader import make_reader

    topics = set()
    for f in sorted(folder.rglob("*.mcap")):
        assert ERASED.encode() not in f.read_bytes(), f"{f} holds {ERASED}"
        with open(f, "rb") as fh:
            r = make_reader(fh)
            topics |= {ch.topic for _, ch, _ in r.iter_messages()}
            for md in r.iter_metadata():
                assert ERASED not in str(md.metadata), (f, md.name)
    return topics


def test_deleting_a_person_from_a_running_store_leaves_nothing_of_them(router, processes, tmp_path):
    rec = tmp_path / "rec"
    old = record(rec, "home/p09", "20261101T100000Z", 5)  # a recording past the retention age
    month_ago = time.time() - 31 * 86400
    os.utime(old, (month_ago, month_ago))
    store = start_store(processes, router, rec, "--retention-days", "30")
    store.wait_for(r"store: retention: prune older than 30 d: 1 file\(s\), 5 message\(s\)")
    load = start_load(processes, router, tmp_path / "pub.json", 2.0, "--linger-s", "60", subjects=f"{ERASED},{KEPT}")
    session = open_session(BusConfig(connect=(router.endpoint,), open_timeout_s=10.0), who="test")
    try:
        deadline = time.monotonic() + 30
        while history_count(session, ERASED) < 100 or history_count(session, KEPT) < 100:
            assert time.monotonic() < deadline, "the store never held both people"
            time.sleep(0.5)
        # erase once the person's messages have all been published (they linger in the caches): what a
        # publisher sends after the erasure is new data and is archived (under load this test deleted while
        # the 2-s stream was still running, and the rest of it came back as a new file)
        load.wait_for("store-load: published", timeout=60)
        time.sleep(2 * FLUSH_S + 0.5)  # the store has written what was published
        kept_before = history_count(session, KEPT)

        delete = processes.start("delete", "store", "delete", "--subject", ERASED, "--dir", str(rec))
        assert delete.wait(timeout=60) == 0, delete.output
        summary = delete.output.splitlines()[-1]
        assert summary.startswith(f"erase {ERASED}: 1 file(s), ") and " 0 message(s)" not in summary, delete.output
        assert delete.output.count("removed clinic/p01/") == 1
        assert "store: erase clinic/p01: 1 file(s)" in store.wait_for(r"store: erase clinic/p01").string

        assert history_count(session, ERASED) == 0
        assert history_count(session, KEPT) >= kept_before  # the other person is untouched
        # restarted while the publishers still hold the erased person's messages: the cache sweep offers them
        # again, and the tombstone keeps them out
        assert store.terminate() == 0
        store = start_store(processes, router, rec)
        store.wait_for(r"store: [1-9]\d* message\(s\) offered by the publishers' caches", timeout=30)
        time.sleep(1.0)  # a few write ticks
        assert history_count(session, ERASED) == 0 and history_count(session, KEPT) >= kept_before
    finally:
        session.close()
    assert store.terminate() == 0
    topics = recorded_subjects(rec)
    assert topics and all(t.startswith(f"mocap/{KEPT}/") or t.startswith(f"foxglove/{KEPT}/") for t in topics)
    assert not (rec / "clinic" / "p01").exists() and not old.exists()
