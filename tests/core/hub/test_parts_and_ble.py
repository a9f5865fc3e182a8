"""Datasheet scaling of the two parts, saturation, and the BLE node packet codec."""

from __future__ import annotations

import math

import numpy as np
import pytest

from imocap.core.hub import ble
from imocap.core.hub.parts import PartError, part_model
from imocap.core.sim.parts import G0 as G


def test_one_g_reads_2048_counts_at_16g_and_one_degree_per_second_reads_16_4_counts_at_2000dps():
    p = part_model("icm20602_mmc3416", 16, 2000)
    acc, gyr, mag, temp, _ = p.counts([[0, 0, G]], [[math.radians(100), 0, 0]], [[100.0, 0, 0]], [25.0])
    assert acc[0, 2] == 2048 and gyr[0, 0] == 1640 and mag[0, 0] == 2048 and temp[0] == 0


def test_mpu9150_magnetometer_is_0_3_microtesla_per_count_and_temperature_340_per_degree():
    p = part_model("mpu9150", 2, 250)
    acc, _, mag, temp, _ = p.counts([[0, 0, G]], [[0, 0, 0]], [[30.0, 0, 0]], [36.0])
    assert acc[0, 2] == 16384 and mag[0, 0] == 100 and temp[0] == 340


def test_values_beyond_the_range_saturate_at_int16_and_are_flagged():
    p = part_model()
    acc, _, _, _, sat = p.counts([[0, 0, 20 * G]], [[0, 0, 0]], [[0, 0, 0]])
    assert acc[0, 2] == 32767 and sat[0][0] and not sat[1][0]


def test_counts_round_trip_to_si_within_half_an_lsb():
    p = part_model()
    x = np.random.default_rng(1).uniform(-100, 100, (50, 3))
    acc, gyr, mag, _, _ = p.counts(x, x / 10, x)
    a, g, m, _ = p.to_si(acc, gyr, mag)
    assert np.all(np.abs(a - x) <= p.acc_lsb / 2 + 1e-12) and np.all(np.abs(m - x) <= p.mag_lsb / 2 + 1e-12)


def test_unknown_part_or_range_says_what_is_known():
    with pytest.raises(PartError, match="known: icm20602_mmc3416, mpu9150"):
        part_model("bmi160")
    with pytest.raises(PartError, match="not offered"):
        part_model("mpu9150", acc_range_g=3)


def _packet(seq, t0=0, n=4, node=7):
    rng = np.random.default_rng(seq)
    return ble.encode_packet(
        node_id=node,
        seq=seq,
        t0_us=t0,
        dt_us=5000,
        acc=rng.integers(-999, 999, (n, 3)),
        gyr=rng.integers(-999, 999, (n, 3)),
        mag=rng.integers(-999, 999, (n, 3)),
        mag_valid=[1, 0, 1, 0][:n],
    )


def test_ble_packets_are_fixed_size_and_decode_with_per_sample_times():
    d = ble.BleNodeDecoder(7)
    p = _packet(0)
    assert len(p) == ble.PACKET_SIZE == 94
    s = d.feed(p, 0)
    assert np.array_equal(s.t_ns, [0, 5_000_000, 10_000_000, 15_000_000])
    assert list(s.status & 1) == [1, 0, 1, 0] and s.acc.shape == (4, 3)
    s2 = d.feed(_packet(1, 20_000), 0)
    assert s2.t_ns[0] == 20_000_000 and np.array_equal(s2.seq, [4, 5, 6, 7])


def test_ble_bad_packets_are_counted_never_raised():
    d = ble.BleNodeDecoder(7)
    p = bytearray(_packet(0))
    p[30] ^= 1
    for bad in (b"", b"\x00" * 94, bytes(p), _packet(0)[:-1], _packet(0, node=8)):
        assert d.feed(bad).t_ns.shape == (0,)
    assert d.stats.crc_errors == 1 and d.stats.bad_size == 2 and d.stats.bad_magic == 1 and d.stats.wrong_node == 1


def test_ble_sequence_gap_and_duplicate_are_detected():
    d = ble.BleNodeDecoder(7)
    d.feed(_packet(0, 0))
    d.feed(_packet(3, 60_000))
    assert d.feed(_packet(3, 60_000)).t_ns.shape == (0,)
    assert d.timeline.stats.missing_frames == 2 and d.timeline.stats.duplicates == 1


def test_mpu9150_magnetometer_saturates_at_its_13_bit_range():
    p = part_model("mpu9150")
    _, _, mag, _, sat = p.counts([[0, 0, 0]], [[0, 0, 0]], [[2000.0, 0, 0]])
    assert mag[0, 0] == 4095 and sat[2][0]
