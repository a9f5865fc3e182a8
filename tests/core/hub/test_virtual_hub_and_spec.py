"""The virtual hub's frames decode back to its recording; the spec's worked example is the encoder's bytes."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from imocap.core.hub.decoder import DecodedFrames, HubDecoder
from imocap.core.hub.frame import encode_frames
from imocap.core.hub.protocol import NodeStatus
from imocap.core.hub.virtual_hub import ClockJump, Dropout, VirtualHub, VirtualHubConfig
from imocap.core.recording import Recording

SPEC = Path(__file__).resolve().parents[3] / "proto" / "hub_protocol.md"


def _rec(T=400, S=3, rate=1000.0):
    t = np.arange(T) / rate
    acc = np.stack([np.sin(t), np.cos(t), 9.81 + 0 * t], -1)[:, None, :].repeat(S, 1)
    gyr = 0.5 * acc
    mag = np.tile([20.0, 5.0, -40.0], (T, S, 1))
    return Recording(
        t_ns=(t * 1e9).astype(np.int64), sensors=[f"s{i}" for i in range(S)], acc=acc, gyr=gyr, mag=mag, rate_hz=rate
    )


def _decode(hub, n):
    d = HubDecoder()
    return DecodedFrames.concat([d.feed(hub.chunk(i, 50).data) for i in range(0, n, 50)]), d.stats


def test_frames_carry_the_recording_scaled_by_the_part():
    rec = _rec()
    hub = VirtualHub(rec, VirtualHubConfig(rate_hz=1000.0))
    got, stats = _decode(hub, 200)
    assert got.n_frames == 200 and stats.crc_errors == 0
    acc = got.acc.reshape(200, 3, 3) * hub.part.acc_lsb
    assert np.allclose(acc, rec.acc[:200], atol=hub.part.acc_lsb / 2 + 1e-12)
    mag_valid = (got.status.reshape(200, 3) & NodeStatus.MAG_VALID) != 0
    assert np.array_equal(mag_valid[:, 0], np.arange(200) % 2 == 0)


def test_a_node_dropout_leaves_its_records_out_and_a_clock_jump_is_detected():
    hub = VirtualHub(_rec(), VirtualHubConfig(dropouts=(Dropout(2, 0.05, 0.05),), clock_jumps=(ClockJump(0.1, 0.3),)))
    got, stats = _decode(hub, 200)
    counts = np.bincount(got.node_id, minlength=4)
    assert counts[1] == counts[3] == 200 and counts[2] == 150
    assert stats.clock_jumps == 1 and np.all(np.diff(got.t_ns) == 1_000_000)


def test_more_nodes_than_sensors_reuse_them_with_their_own_names():
    hub = VirtualHub(_rec(S=2), VirtualHubConfig(n_nodes=5))
    assert [n.sensor for n in hub.nodes] == ["s0", "s1", "node03", "node04", "node05"]
    assert set(hub.ingest_nodes("demo/s01")) == {"1", "2", "3", "4", "5"}


def test_spec_worked_example_is_what_the_encoder_writes():
    text = SPEC.read_text()
    m = re.search(r"36 bytes in all: `([0-9A-F ]+)`", text)
    spec_bytes = bytes.fromhex(m.group(1))
    a = encode_frames(
        seq=[258],
        time_us=[1_000_000],
        node_ids=[3],
        acc=[[[0, 0, 2048]]],
        gyr=[[[164, -164, 0]]],
        mag=[[[410, 102, -819]]],
        temp=[[1634]],
        status=[[3]],
        hub_id=1,
    )
    assert a.tobytes() == spec_bytes
    got = HubDecoder().feed(spec_bytes)
    assert got.seq.tolist() == [258] and got.t_ns.tolist() == [1_000_000_000] and got.node_id.tolist() == [3]
