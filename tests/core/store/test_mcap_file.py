"""Recording files: what a crash or a full disk can cost, and that recovery always gives a valid file."""

from __future__ import annotations

import errno
import os

import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from mcap_protobuf.schema import build_file_descriptor_set

from imocap.bus.codec import ImuBatch, PoseFrame
from imocap.core.store.mcap_file import (
    McapFileWriter,
    SchemaSpec,
    StoredMessage,
    file_metadata,
    is_complete,
    read_messages,
    recover,
    scan,
)

SCHEMAS = {
    "pose": SchemaSpec("imocap.v1.PoseFrame", build_file_descriptor_set(PoseFrame).SerializeToString()),
    "raw": SchemaSpec("imocap.v1.ImuBatch", build_file_descriptor_set(ImuBatch).SerializeToString()),
}


def schema_for(topic: str):
    return SCHEMAS[topic.rsplit("/", 1)[-1]]


def message(i: int) -> StoredMessage:
    if i % 3:
        data = PoseFrame(subject="a/b", t_ns=i, joint_rotvec=[i * 1e-3] * 72).SerializeToString()
        return StoredMessage("mocap/a/b/pose", i, 10**18 + i, data, source="zid/1", sn=i)
    data = ImuBatch(subject="a/b", sensor="head", t_ns=[i], acc=[0.0, 0.0, 9.81]).SerializeToString()
    return StoredMessage("mocap/a/b/imu/head/raw", i, 10**18 + i, data, source="zid/2", sn=i)


def write(path, n: int, flush_every: int, opener=open) -> tuple[McapFileWriter, list[int]]:
    """Write n messages, flushing every flush_every; returns the writer and the file size after each flush."""
    w = McapFileWriter(path, schema_for, fsync=False, opener=opener)
    sizes = []
    for i in range(n):
        w.add(message(i))
        if i % flush_every == flush_every - 1:
            w.flush()
            sizes.append((i + 1, w.bytes_on_disk))
    return w, sizes


def test_finished_file_has_schemas_index_and_decodes(tmp_path):
    p = tmp_path / "a.mcap"
    w, _ = write(p, 300, 50)
    w.finish({"imocap": {"subject": "a/b"}})
    assert is_complete(p)
    with open(p, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        s = r.get_summary()
        assert s.statistics.message_count == 300 and len(s.chunk_indexes) >= 6  # one chunk per flush
        decoded = [(ch.topic, m.log_time, dec) for _, ch, m, dec in r.iter_decoded_messages()]
    assert [t for _, t, _ in decoded] == list(range(300))
    assert all(dec.t_ns == t if topic.endswith("pose") else dec.t_ns[0] == t for topic, t, dec in decoded)


@pytest.mark.parametrize("cut_back", [1, 7, 100, 1000, 5000])
def test_a_file_cut_anywhere_recovers_every_flushed_message(tmp_path, cut_back):
    """A kill -9 leaves the file cut after some complete chunk plus part of the next: every message
    flushed before the cut reads back after recovery, and the file is valid."""
    p = tmp_path / "a.mcap"
    w, sizes = write(p, 1000, 100)
    w.abandon()
    size = os.path.getsize(p)
    cut = size - cut_back
    os.truncate(p, cut)
    flushed_before_cut = max([n for n, s in sizes if s <= cut], default=0)
    assert not is_complete(p)
    r = recover(p)
    assert is_complete(p)
    got = [m.log_time for _, m, _ in read_messages(p)]
    assert got == list(range(len(got))) and len(got) >= flushed_before_cut
    assert r.messages == len(got) and 0 < r.dropped_bytes < cut
    assert int(file_metadata(p)["imocap.recovered"]["bytes_dropped"]) == r.dropped_bytes


def test_recovery_keeps_each_topics_last_publisher_and_sequence(tmp_path):
    p = tmp_path / "a.mcap"
    w, _ = write(p, 99, 33)
    w.abandon()
    r = recover(p)
    assert r.sources == {"mocap/a/b/pose": ("zid/1", 98), "mocap/a/b/imu/head/raw": ("zid/2", 96)}
    assert scan(p).sources == r.sources  # written into the recovered file


class FullDisk:
    """A file whose disk fills up after ``room`` bytes (then every write raises ENOSPC)."""

    def __init__(self, f, room: int) -> None:
        self._f, self.room = f, room

    def write(self, b) -> int:
        if self.room < len(b):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.room -= len(b)
        return self._f.write(b)

    def __getattr__(self, name):
        return getattr(self._f, name)


def test_a_full_disk_loses_nothing_and_leaves_no_corrupt_file(tmp_path):
    p = tmp_path / "a.mcap"
    w = McapFileWriter(p, schema_for, fsync=False, opener=lambda path, mode: FullDisk(open(path, mode), 20_000))
    written, held = 0, []
    with pytest.raises(OSError) as e:
        for i in range(2000):
            w.add(message(i))
            written = i + 1
            if i % 50 == 49:
                w.flush()
    assert e.value.errno == errno.ENOSPC and w.broken
    held = list(w.unflushed) + [message(written)]  # what the store keeps in memory for the next file
    w.abandon()
    recover(p)  # once there is room again
    on_disk = [m.log_time for _, m, _ in read_messages(p)]
    assert is_complete(p) and on_disk == list(range(len(on_disk)))
    assert sorted(on_disk + [m.log_time for m in held]) == list(range(written + 1))


def test_scan_reads_an_open_file_up_to_what_is_flushed(tmp_path):
    p = tmp_path / "a.mcap"
    w, _ = write(p, 250, 100)
    w.flush()
    got = []
    res = scan(p, lambda ch, m: got.append(m.log_time), limit_bytes=w.bytes_on_disk)
    assert got == list(range(250)) and not res.complete
    w.finish()
