"""SegmentTracker: exact slerp resampling onto the hub-time grid, stale sensors flagged with growing σ,
bad input counted and never crashing; the batch form is the same tracker."""

from __future__ import annotations

import numpy as np
import pytest

from imocap.core import rotations as rot
from imocap.core.anatomy.calibration import AnatomyCalibration
from imocap.core.anatomy.drift import DriftParams
from imocap.core.anatomy.timeline import (
    STALE_SIGMA_RATE,
    SegmentBlock,
    SegmentTracker,
    segments_from_orientations,
    sigma_from_cov,
)

SENSORS = ("left_wrist", "right_wrist", "left_lower_leg", "right_lower_leg", "head", "pelvis")
SEGMENTS = ("left_elbow", "right_elbow", "left_knee", "right_knee", "head", "pelvis")
OFF = DriftParams(enabled=False)


def _cal(mount_deg=0.0) -> AnatomyCalibration:
    m = rot.from_rotvec(np.array([0.0, 0.0, np.deg2rad(mount_deg)]))
    S = len(SENSORS)
    return AnatomyCalibration(
        sensors=SENSORS,
        segments=SEGMENTS,
        q_segment_from_sensor=np.broadcast_to(m, (S, 4)),
        q_world_from_earth=rot.identity((S,)),
        q_reference_segment=rot.identity((S,)),
        method="static",
        quality={},
        t_ns=0,
        subject="t",
    )


def _spin(t_ns, rate=1.3, axis=(0.3, -0.5, 0.8)):
    """[N, 4] rotation about a fixed axis at a constant rate (rad/s): slerp is exact on it."""
    a = np.asarray(axis) / np.linalg.norm(axis)
    return rot.from_rotvec((np.asarray(t_ns) * 1e-9 * rate)[:, None] * a)


def _push_all(tr, t, q, cov=None, skip=()):
    for name in SENSORS:
        if name not in skip:
            tr.push(name, t, q, cov)


def test_slerp_resampling_is_exact_on_a_constant_rate_rotation():
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.integers(8_000_000, 12_000_000, 300)).astype(np.int64)  # ~100 Hz with jitter
    tr = SegmentTracker(_cal(20.0), rate_hz=60.0, drift_params=OFF)
    _push_all(tr, t, _spin(t))
    block = tr.pull()
    step = round(1e9 / 60)
    assert np.all(block.t_ns % step == 0) and np.all(np.diff(block.t_ns) == step)
    assert block.t_ns[0] >= t[0] and block.t_ns[-1] <= t[-1]
    expect = _cal(20.0).apply(np.repeat(_spin(block.t_ns)[:, None], 6, axis=1))
    assert np.rad2deg(rot.angle_between(block.q_world_from_segment, expect)).max() < 1e-9
    assert not block.stale.any()


def test_a_frame_waits_for_a_late_sensor_then_goes_out_stale_with_growing_sigma():
    t = np.arange(0, 1_000_000_000, 10_000_000, dtype=np.int64)  # 1 s at 100 Hz
    cov = np.broadcast_to(np.diag([1e-4, 4e-4, 1e-4]), (len(t), 3, 3))
    tr = SegmentTracker(_cal(), rate_hz=60.0, stale_after_s=0.1, drift_params=OFF)
    _push_all(tr, t, _spin(t), cov, skip=("head",))
    tr.push("head", t[:50], _spin(t[:50]), cov[:50])  # the head stops at 0.49 s
    block = tr.pull()
    k = SENSORS.index("head")
    # emitted up to 0.1 s behind the newest sample; the head is stale after its last sample
    assert block.t_ns[-1] < t[-1] - 100_000_000 and block.t_ns[-1] >= t[-1] - 100_000_000 - 16_666_667
    late = block.t_ns > t[49]
    assert np.array_equal(block.stale[:, k], late) and not block.stale[:, :k].any()
    age = (block.t_ns[late] - t[49]) * 1e-9
    assert np.allclose(block.sigma[late, k], np.sqrt(0.02**2 + (STALE_SIGMA_RATE * age) ** 2))
    assert np.allclose(block.sigma[~late, k], 0.02)  # sqrt of the largest eigenvalue (4e-4 rad²)
    held = block.q_world_from_segment[late, k]
    assert np.allclose(held, held[0])  # held, never extrapolated


def test_samples_going_back_in_time_unknown_sensors_and_nan_are_counted_not_fatal():
    t = np.arange(0, 500_000_000, 10_000_000, dtype=np.int64)
    q = _spin(t)
    tr = SegmentTracker(_cal(), drift_params=OFF)
    _push_all(tr, t, q)
    first = tr.pull()
    assert tr.push("left_wrist", t[10:20], q[10:20]) == 0  # a repeated (older) batch
    assert tr.dropped["left_wrist"] == 10
    bad = q[:3].copy()
    bad[1] = np.nan
    assert tr.push("pelvis", t[-1] + np.array([1, 2, 3]) * 10_000_000, bad) == 2
    assert tr.dropped["pelvis"] == 1
    assert tr.push("left_toe", t, q) == 0 and tr.ignored["left_toe"] == len(t)
    back = np.array([t[-1] + 10_000_000, t[5], t[-1] + 20_000_000])  # one sample jumps back
    assert tr.push("right_wrist", back, q[:3]) == 2 and tr.dropped["right_wrist"] == 1
    tr.pull()
    assert first is not None and first.n_frames > 0
    with pytest.raises(ValueError, match="expected"):
        tr.push("head", t[:3], q[:2])


def test_a_gap_in_all_data_restarts_the_grid_with_an_event():
    t1 = np.arange(0, 300_000_000, 10_000_000, dtype=np.int64)
    t2 = t1 + 3600 * 10**9  # an hour later
    tr = SegmentTracker(_cal(), drift_params=OFF)
    _push_all(tr, t1, _spin(t1))
    a = tr.pull()
    _push_all(tr, t2, _spin(t2))
    b = tr.pull()
    assert b.n_frames < 40  # not an hour of stale frames
    jumps = [e for e in b.events if e["kind"] == "time_jump"]
    assert len(jumps) == 1 and jumps[0]["skipped_frames"] > 200_000
    assert a.t_ns[-1] < b.t_ns[0]


def test_batch_equals_streaming_in_small_pieces():
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.integers(4_000_000, 6_000_000, 400)).astype(np.int64)
    q = _spin(t)
    cov = np.broadcast_to(np.eye(3) * 1e-4, (len(t), 3, 3))
    whole = segments_from_orientations(_cal(10), t, np.repeat(q[:, None], 6, 1), np.repeat(cov[:, None], 6, 1), 60.0)
    tr = SegmentTracker(_cal(10), rate_hz=60.0, stale_after_s=10.0)
    blocks = []
    for a in range(0, len(t), 7):
        _push_all(tr, t[a : a + 7], q[a : a + 7], cov[a : a + 7])
        b = tr.pull()
        if b is not None:
            blocks.append(b)
    blocks.append(tr.pull(flush=True))
    s = SegmentBlock.concatenate([b for b in blocks if b is not None])
    assert np.array_equal(s.t_ns, whole.t_ns)
    assert np.allclose(s.q_world_from_segment, whole.q_world_from_segment, atol=1e-12)
    assert np.allclose(s.sigma, whole.sigma)


def test_sigma_is_the_square_root_of_the_largest_covariance_eigenvalue():
    rng = np.random.default_rng(2)
    A = rng.normal(size=(5, 3, 3))
    cov = A @ np.swapaxes(A, -1, -2) * 1e-4
    assert np.allclose(sigma_from_cov(cov), np.sqrt(np.linalg.eigvalsh(cov)[:, -1]))
    assert np.isnan(sigma_from_cov(np.full((3, 3), np.nan)))
