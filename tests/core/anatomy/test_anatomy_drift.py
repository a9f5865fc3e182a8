"""Drift correction (eq. 5.8–5.10): neutral poses are found at rest, never in gait; offsets change only then."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from anatomy_helpers import rest_walk_recording, window  # noqa: E402

from imocap.core import rotations as rot  # noqa: E402
from imocap.core.anatomy import reference as ref  # noqa: E402
from imocap.core.anatomy.calibration import calibrate_static  # noqa: E402
from imocap.core.anatomy.drift import DriftParams, DriftState, correct_drift, drift_update  # noqa: E402
from imocap.core.anatomy.stillness import angular_rate  # noqa: E402


def _setup(drift_deg=(0, 0, 6, 0, -4, 0)):
    m, rec, subj = rest_walk_recording()
    a, b = window(m, "i_pose")
    q = rec.q_world_from_sensor
    cal = calibrate_static(q[a:b], rec.sensors, t_ns=rec.t_ns[a:b], subject=subj)
    T = len(q)
    # each sensor's earth frame turns slowly (fusion heading drift), linearly to drift_deg at the end
    drift = np.deg2rad(np.asarray(drift_deg, dtype=float))[None] * np.linspace(0, 1, T)[:, None]
    q_seen = rot.mul(ref.heading_rotation(drift), q)
    return m, rec, cal, q_seen


def _middle(m, name, occurrence, margin_frames=45):
    a, b = window(m, name, occurrence)
    return slice(a + margin_frames, b - margin_frames)


@pytest.mark.parametrize("use_acc", [True, False])
def test_neutral_pose_detection_fires_on_rests_and_not_during_gait(use_acc):
    m, rec, cal, q_seen = _setup()
    _, neutral, _ = correct_drift(cal, rec.t_ns, q_seen, rec.acc if use_acc else None)
    for k in (0, 1):
        assert not neutral[_middle(m, "walk", k)].any()  # steady gait (standing start/stop excluded)
        a, b = window(m, "rest", k)
        assert neutral[a:b].mean() > 0.25  # relaxed standing is found (after the averaging settles)


def test_offsets_never_change_while_moving():
    m, rec, cal, q_seen = _setup()
    off, neutral, events = correct_drift(cal, rec.t_ns, q_seen, rec.acc)
    changed = np.flatnonzero(np.any(np.abs(np.diff(off, axis=0)) > 0, axis=(1, 2))) + 1
    assert changed.size >= 2 and len(events) >= 2
    true_rate = angular_rate(rec.extras["truth_q_world_from_segment"], rec.t_ns)
    assert neutral[changed].all()
    assert true_rate[changed].max() < DriftParams().max_rate  # every segment was still
    for k in (0, 1):
        seg = _middle(m, "walk", k, margin_frames=0)
        assert np.array_equal(off[seg.start], off[seg.stop - 1])  # constant through each walk


def test_drift_correction_removes_a_slow_heading_drift_at_each_rest():
    m, rec, cal, q_seen = _setup(drift_deg=(0, 0, 6, 0, -4, 0))
    off, _, events = correct_drift(cal, rec.t_ns, q_seen, rec.acc)
    truth = rec.extras["truth_q_world_from_segment"]
    a, b = window(m, "rest", 1)
    end = slice(b - 15, b)
    with_corr = np.rad2deg(rot.angle_between(cal.apply(q_seen[end], off[end]), truth[end])).max(axis=0)
    without = np.rad2deg(rot.angle_between(cal.apply(q_seen[end]), truth[end])).max(axis=0)
    assert without[2] > 5.5 and without[4] > 3.5  # the drift as injected
    assert with_corr[2] < 1.5 and with_corr[4] < 1.5  # corrected to within ε1 + posture
    assert {e.sensor for e in events} >= {"left_lower_leg", "head"}
    assert all(e.sensor != "pelvis" for e in events)  # the root defines the world


def test_no_correction_without_drift_beyond_eps1():
    m, rec, cal, q_seen = _setup(drift_deg=(0, 0, 0, 0, 0, 0))
    params = DriftParams(eps1=np.deg2rad(3.5))  # above the rest's head turns (±3° of sway)
    off, neutral, events = correct_drift(cal, rec.t_ns, q_seen, rec.acc, params)
    assert neutral.any() and events == []
    assert np.allclose(off, cal.q_world_from_earth[None])


def test_block_by_block_equals_one_block():
    m, rec, cal, q_seen = _setup()
    p = DriftParams()
    _, off1, n1, ev1 = drift_update(DriftState.initial(cal), p, cal, rec.t_ns, q_seen, rec.acc)
    st = DriftState.initial(cal)
    offs, ns, evs = [], [], []
    for a in range(0, len(rec.t_ns), 37):
        sl = slice(a, a + 37)
        st, o, n, e = drift_update(st, p, cal, rec.t_ns[sl], q_seen[sl], rec.acc[sl])
        offs.append(o)
        ns.append(n)
        evs += e
    assert np.array_equal(np.concatenate(ns), n1)
    assert np.allclose(np.concatenate(offs), off1, atol=1e-12)
    assert [(e.sensor, e.t_ns) for e in evs] == [(e.sensor, e.t_ns) for e in ev1]
