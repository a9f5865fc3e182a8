"""Throughput mode (correction_rate_hz > 0): fast path = reference, accuracy, per-sample outputs and flags."""

from __future__ import annotations

import numpy as np
import pytest
from fusion_signals import broad_file, synth, wobble
from test_ekf2 import _fast, _hard_case, _reference

from imocap.core import rotations as rot
from imocap.core.fusion.flags import Flag
from imocap.core.fusion.params import Ekf1Params, Ekf2Params
from imocap.core.fusion.run import run_filter
from imocap.core.fusion.state import window_samples

P = Ekf2Params(correction_rate_hz=25.0)  # windows of 4 samples at 100 Hz


def test_window_length_follows_the_rate_and_ekf1_corrects_every_sample():
    rates = np.array([1000.0, 285.714, 100.0, 60.0, 20.0])
    assert window_samples(rates, Ekf2Params(correction_rate_hz=50.0)).tolist() == [20, 6, 2, 1, 1]
    assert window_samples(rates, Ekf2Params()).tolist() == [1] * 5  # default: every sample
    ekf1 = Ekf1Params().to_ekf2().replace(correction_rate_hz=50.0)
    assert window_samples(rates, ekf1).tolist() == [1] * 5


@pytest.mark.parametrize("rate_average", [False, True], ids=["rate", "averaged-rate"])
def test_fast_path_equals_reference_sample_by_sample_in_throughput_mode(rate_average):
    d, mag, t_ns = _hard_case()
    p = P.replace(rate_average=rate_average)  # averaged: eq. 4.8 per sample inside the window
    ref = _reference(d["gyr"], d["acc"], mag, d["rate"], p, t_ns)
    fast = _fast(d["gyr"], d["acc"], mag, d["rate"], p, t_ns)
    assert np.max(np.abs(fast[0] - ref[0])) < 1e-9
    assert np.max(np.abs(fast[1] - ref[1])) < 1e-12
    assert np.max(np.abs(fast[2] - ref[2])) < 1e-12
    assert np.array_equal(fast[3], ref[3])
    assert np.any(ref[3] & Flag.MAG_DISTURBED) and np.any(ref[3] & Flag.TIME_GAP)


def test_fast_path_equals_reference_in_throughput_mode_on_a_real_broad_trial():
    with np.load(broad_file("32_disturbed_attached_magnet")) as f:
        sl = slice(10000, 12500)
        gyr, acc, mag = (f[k][sl].astype(np.float64) for k in ("gyr", "acc", "mag"))
        rate = float(f["rate_hz"])
    p = Ekf2Params(correction_rate_hz=50.0)  # 6 samples per correction at 285.7 Hz
    ref = _reference(gyr, acc, mag, rate, p)
    fast = _fast(gyr, acc, mag, rate, p)
    assert np.max(np.abs(fast[0] - ref[0])) < 1e-9
    assert np.array_equal(fast[3], ref[3])


@pytest.mark.parametrize("rotvec", [[2.5, 0.5, 1.0], [0.0, 3.1, 0.0]])
def test_throughput_mode_converges_from_identity_within_two_seconds(rotvec):
    d = synth(seconds=4.0, rate=100.0, q0=rot.from_rotvec(rotvec))
    res = run_filter(d["acc"], d["gyr"], d["mag"], 100.0, params=P)
    err = np.degrees(rot.angle_between(res.q_world_from_sensor, d["q"]))
    assert np.max(err[200:]) < 2.0


def test_throughput_mode_tracks_motion_as_well_as_correcting_every_sample():
    d = synth(seconds=30.0, rate=200.0, rate_fn=lambda t: 2.0 * wobble(t), seed=3)
    errs = {}
    for name, p in (("every", Ekf2Params()), ("window", Ekf2Params(correction_rate_hz=25.0))):
        res = run_filter(d["acc"], d["gyr"], d["mag"], 200.0, params=p)
        errs[name] = np.degrees(rot.angle_between(res.q_world_from_sensor, d["q"]))[1000:]
    assert np.median(errs["window"]) < np.median(errs["every"]) + 0.3
    assert np.max(errs["window"]) < 3.0


def test_samples_before_the_first_correction_are_flagged_converging():
    d = synth(seconds=3.0, rate=100.0, q0=rot.from_rotvec([2.5, 0.5, 1.0]))
    res = run_filter(d["acc"], d["gyr"], d["mag"], 100.0, params=P)
    assert np.all(res.flags[:4] & Flag.CONVERGING)  # the first window: no correction yet
    assert not np.any(res.flags[250:] & Flag.CONVERGING)


def test_samples_inside_a_window_carry_the_last_correction_by_the_gyro():
    d = synth(seconds=6.0, rate=100.0, rate_fn=wobble)
    res = run_filter(d["acc"], d["gyr"], d["mag"], 100.0, params=P)
    q = res.q_world_from_sensor
    assert np.allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-12)
    step = np.degrees(rot.angle_between(q[1:], q[:-1]))
    turn = np.degrees(np.linalg.norm(d["gyr"][1:], axis=-1) / 100.0)
    # inside a window the output moves by the gyro alone (no correction jumps)
    inside = np.arange(len(step)) % 4 != 2  # step i ends at sample i + 1; corrections at samples 3, 7, …
    assert np.max(np.abs(step - turn)[inside][200:]) < 0.02
    # the covariance grows inside a window and shrinks at its correction
    tr = np.trace(res.cov, axis1=1, axis2=2)[400:420]
    assert np.all(np.diff(tr)[np.arange(19) % 4 != 2] > 0)


@pytest.mark.parametrize(
    "spoil, flag",
    [
        (lambda d: d["gyr"].__setitem__((301, 0), np.nan), Flag.GYR_INVALID),
        (lambda d: d["acc"].__setitem__(301, 0.0), Flag.ACC_INVALID),
        (lambda d: d["mag"].__setitem__(301, np.nan), Flag.MAG_INVALID),
    ],
)
def test_a_bad_sample_inside_a_window_is_flagged_on_that_sample_only(spoil, flag):
    d = synth(seconds=4.0, rate=100.0, rate_fn=wobble)
    spoil(d)
    res = run_filter(d["acc"], d["gyr"], d["mag"], 100.0, params=P)
    assert res.flags[301] & flag
    assert not np.any(res.flags[:301] & flag) and not np.any(res.flags[302:] & flag)
    err = np.degrees(rot.angle_between(res.q_world_from_sensor, d["q"]))
    assert np.max(err[250:350]) < 3.0


def test_throughput_mode_never_gives_nan_on_garbage_and_flags_time_errors():
    rng = np.random.default_rng(0)
    d = synth(seconds=6.0, rate=100.0, rate_fn=wobble)
    for name in ("gyr", "acc", "mag"):
        idx = rng.choice(600, 40, replace=False)
        d[name][idx[:20]] = np.nan
        d[name][idx[20:]] = rng.choice([np.inf, 0.0, 1e6], size=(20, 1))
    t_ns = (np.arange(600) * 1e7).astype(np.int64)
    t_ns[200] = t_ns[199] - 5_000_000
    t_ns[400:] += 300_000_000
    res = run_filter(d["acc"], d["gyr"], d["mag"], 100.0, t_ns=t_ns, params=P)
    assert np.all(np.isfinite(res.q_world_from_sensor)) and np.all(np.isfinite(res.cov))
    assert res.flags[200] & Flag.TIME_BACKWARDS and res.flags[400] & Flag.TIME_GAP
