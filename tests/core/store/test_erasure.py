"""Erasure and retention on the files (no store running): what is removed, what stays, what is said."""

from __future__ import annotations

import os
import time

import pytest

from imocap.bus.codec import PoseFrame
from imocap.core.store import erasure
from imocap.core.store.layout import file_path, recordings
from imocap.core.store.mcap_file import McapFileWriter, StoredMessage
from services.store.schemas import schema_for


def record(root, subject: str, session: str, n: int, *, finish: bool = True):
    """A recording of ``n`` poses of ``subject`` (a truncated one without ``finish``)."""
    path = file_path(root, subject, session, 0)
    path.parent.mkdir(parents=True, exist_ok=True)
    w = McapFileWriter(path, schema_for, fsync=False)
    for i in range(n):
        data = PoseFrame(subject=subject, t_ns=i, joint_rotvec=[0.0] * 72).SerializeToString()
        w.add(StoredMessage(f"mocap/{subject}/pose", i, 10**18 + i, data, source="zid/1", sn=i + 1))
    w.finish() if finish else (w.flush(), w.abandon())
    return path


def test_erasing_a_person_removes_all_their_sessions_and_says_what_was_removed(tmp_path):
    record(tmp_path, "clinic/p01", "20261221T100000Z", 30)
    record(tmp_path, "clinic/p01", "20261221T110000Z", 20, finish=False)  # a crash left it truncated
    keep = record(tmp_path, "clinic/p02", "20261221T100000Z", 10)
    removal = erasure.carry_out(tmp_path, {"erase": "clinic/p01"})
    assert [f.messages for f in removal.files] == [30, 20] and removal.messages == 50
    assert removal.lines()[-1].startswith("erase clinic/p01: 2 file(s), 50 message(s)")
    assert recordings(tmp_path) == [keep] and not (tmp_path / "clinic" / "p01").exists()
    # the tombstone: the erased key's last publisher and sequence number, no data
    assert erasure.tombstones(tmp_path) == {"mocap/clinic/p01/pose": ("zid/1", 20)}
    assert erasure.carry_out(tmp_path, {"erase": "clinic/p01"}).files == []  # nothing left: nothing to say
    erasure.carry_out(tmp_path, {"erase": "clinic/p02"})
    assert not (tmp_path / "clinic").exists()  # the site's folder goes with its last person


@pytest.mark.parametrize("bad", ["../etc", "clinic/..", "clinic", "clinic/p01/x", "_bus", "/p01"])
def test_an_id_that_is_not_a_subject_is_refused_and_removes_nothing(tmp_path, bad):
    keep = record(tmp_path, "clinic/p01", "20261221T100000Z", 3)
    with pytest.raises(ValueError, match="is not a subject id"):
        erasure.carry_out(tmp_path / "clinic", {"erase": bad})
    assert recordings(tmp_path) == [keep]


def test_retention_removes_the_files_last_written_before_the_age_and_keeps_the_rest(tmp_path):
    old = record(tmp_path, "clinic/p01", "20261101T100000Z", 5)
    new = record(tmp_path, "clinic/p01", "20261221T100000Z", 5)
    gone = record(tmp_path, "home/p07", "20261101T100000Z", 5)
    month_ago = time.time() - 31 * 86400
    for p in (old, gone):
        os.utime(p, (month_ago, month_ago))
    removal = erasure.carry_out(tmp_path, {"prune_s": 30 * 86400})
    assert sorted(f.path for f in removal.files) == ["clinic/p01/20261101T100000Z-000.mcap",
                                                      "home/p07/20261101T100000Z-000.mcap"]  # fmt: skip
    assert recordings(tmp_path) == [new] and not (tmp_path / "home").exists()
    assert erasure.expired(tmp_path, 30 * 86400, active={new}) == []
