"""EKF#2 as a whole: fast path = reference, convergence, one test per flag, bad input, state and batching."""

from __future__ import annotations

import numpy as np
import pytest
from fusion_signals import FIELD_ENU, broad_file, synth, wobble

from imocap.core import rotations as rot
from imocap.core.fusion.ekf2 import run_block
from imocap.core.fusion.ekf2_reference import Ekf2Reference
from imocap.core.fusion.flags import Flag
from imocap.core.fusion.params import Ekf1Params, Ekf2Params
from imocap.core.fusion.run import run_filter
from imocap.core.fusion.state import Ekf2State

P = Ekf2Params()


def _reference(gyr, acc, mag, rate, p, t_ns=None):
    f = Ekf2Reference(p, rate)
    T = len(gyr)
    q, cov, b, flags = np.empty((T, 4)), np.empty((T, 3, 3)), np.empty((T, 3)), np.empty(T, dtype=int)
    for k in range(T):
        m = None if np.all(np.isnan(mag[k])) else mag[k]
        q[k], cov[k], b[k], flags[k] = f.step(gyr[k], acc[k], m, None if t_ns is None else int(t_ns[k]))
    return q, cov, b, flags


def _fast(gyr, acc, mag, rate, p, t_ns=None):
    _, out = run_block(Ekf2State.initial(1, rate, p), gyr[:, None], acc[:, None], mag[:, None], t_ns, p)
    return out["q_world_from_sensor"][:, 0], out["cov"][:, 0], out["gyro_bias"][:, 0], out["flags"][:, 0]


def _hard_case(seconds=24.0, rate=100.0):
    """Rest, motion, a magnet brought near (hard iron on the board), absent field samples, a gap."""
    d = synth(seconds=seconds, rate=rate, rate_fn=lambda t: wobble(t) * (t > 6.0)[:, None], gyr_bias=0.006, seed=11)
    mag = d["mag"].copy()
    T = len(mag)
    mag[int(12 * rate) : int(18 * rate)] += np.array([3.0, -15.0, 25.0])  # magnet fixed to the sensor
    mag[int(9 * rate) : int(10 * rate) : 2] = np.nan  # a slower magnetometer for one second
    t_ns = (np.arange(T) * 1e9 / rate).astype(np.int64)
    t_ns[int(20 * rate) :] += int(0.2e9)  # a 0.2 s gap
    return d, mag, t_ns


def test_fast_path_equals_reference_sample_by_sample_on_synthetic_motion():
    d, mag, t_ns = _hard_case()
    ref = _reference(d["gyr"], d["acc"], mag, d["rate"], P, t_ns)
    fast = _fast(d["gyr"], d["acc"], mag, d["rate"], P, t_ns)
    assert np.max(np.abs(fast[0] - ref[0])) < 1e-9
    assert np.max(np.abs(fast[1] - ref[1])) < 1e-12  # rad², covariances are ~1e-5
    assert np.max(np.abs(fast[2] - ref[2])) < 1e-12
    assert np.array_equal(fast[3], ref[3])
    # the case exercised what it should: the magnet was rejected, then its offset estimated
    assert np.any(ref[3] & Flag.MAG_DISTURBED) and np.any(ref[3] & Flag.TIME_GAP)


def test_fast_path_equals_reference_on_a_real_broad_trial():
    with np.load(broad_file("32_disturbed_attached_magnet")) as f:  # the magnet is attached here
        sl = slice(10000, 12500)
        gyr, acc, mag = (f[k][sl].astype(np.float64) for k in ("gyr", "acc", "mag"))
        rate = float(f["rate_hz"])
    ref = _reference(gyr, acc, mag, rate, P)
    fast = _fast(gyr, acc, mag, rate, P)
    assert np.max(np.abs(fast[0] - ref[0])) < 1e-9
    assert np.array_equal(fast[3], ref[3])


@pytest.mark.parametrize(
    "changes",
    [{}, {"bias_motion_tau": 50.0}, {"acc_calib_across": 0.0}, {"qs_rate_sigmas": 0.0}],
    ids=["default", "bias-during-motion", "acc-bias-along-gravity", "thesis-detector"],
)
def test_fast_path_equals_reference_with_a_switch_on_gyro_bias(changes):
    """A 0.04 rad/s bias (beyond qs_rate) at rest, then motion: the detector, the bias and each option alike."""
    p = P.replace(**changes)
    rate = 100.0
    d = synth(seconds=14.0, rate=rate, rate_fn=lambda t: wobble(t) * (t > 8.0)[:, None], gyr_bias=0.04, seed=4)
    ref = _reference(d["gyr"], d["acc"], d["mag"], rate, p)
    fast = _fast(d["gyr"], d["acc"], d["mag"], rate, p)
    assert np.max(np.abs(fast[0] - ref[0])) < 1e-9
    assert np.max(np.abs(fast[2] - ref[2])) < 1e-12
    assert np.array_equal(fast[3], ref[3])
    at_rest = ref[3][: int(8 * rate)] & Flag.QUASI_STATIC
    if changes.get("qs_rate_sigmas") == 0.0:
        assert not np.any(at_rest)  # the thesis' detector never sees this sensor at rest
    else:
        assert np.mean(at_rest != 0) > 0.5 and np.all(np.abs(ref[2][int(8 * rate) - 1] - 0.04) < 2e-3)


def test_ekf1_fast_path_equals_reference():
    d, mag, t_ns = _hard_case(seconds=12.0)
    p = Ekf1Params().to_ekf2()
    ref = _reference(d["gyr"], d["acc"], mag, d["rate"], p, t_ns)
    fast = _fast(d["gyr"], d["acc"], mag, d["rate"], p, t_ns)
    assert np.max(np.abs(fast[0] - ref[0])) < 1e-9
    assert np.array_equal(fast[3], ref[3])


@pytest.mark.parametrize("rotvec", [[2.5, 0.5, 1.0], [0.0, 3.1, 0.0], [0.0, 0.0, -2.0]])
def test_filter_converges_from_identity_within_two_seconds(rotvec):
    d = synth(seconds=3.0, rate=200.0, q0=rot.from_rotvec(rotvec), seed=2)
    res = run_filter(d["acc"], d["gyr"], d["mag"], 200.0)
    err = np.degrees(rot.angle_between(res.q_world_from_sensor, d["q"]))
    assert err[int(2.0 * 200)] < 2.0
    assert not np.any(res.flags[int(2.0 * 200) :] & Flag.CONVERGING)


def test_tracks_a_moving_sensor_within_two_degrees():
    d = synth(seconds=30.0, rate=200.0, rate_fn=wobble, gyr_bias=0.005, seed=4)
    res = run_filter(d["acc"], d["gyr"], d["mag"], 200.0)
    err = np.degrees(rot.angle_between(res.q_world_from_sensor, d["q"]))
    assert np.sqrt(np.mean(err[600:] ** 2)) < 2.0


def _flags(d, mag=None, p=P, t_ns=None, acc=None):
    res = run_filter(
        d["acc"] if acc is None else acc, d["gyr"], d["mag"] if mag is None else mag, d["rate"], params=p, t_ns=t_ns
    )
    return res.flags


def test_flag_quasi_static_at_rest_and_not_in_motion():
    rest = synth(seconds=3.0, rate=100.0)
    assert np.all(_flags(rest)[150:] & Flag.QUASI_STATIC)
    moving = synth(seconds=3.0, rate=100.0, rate_fn=wobble)
    assert not np.any(_flags(moving)[150:] & Flag.QUASI_STATIC)


def test_flag_acc_disturbed_under_sustained_lateral_acceleration():
    rate = 100.0
    t = np.arange(int(20 * rate)) / rate
    push = np.zeros((len(t), 3))
    push[(t > 8) & (t < 14), 0] = 6.0  # 6 m/s² eastward for 6 s (a vehicle, not a hand)
    d = synth(seconds=20.0, rate=rate, acc_world=push)
    f = _flags(d)
    # flagged within a second; a push that lasts is slowly taken for tilt (τ ≈ 3 s), so only
    # its first seconds are flagged — the gyroscope alone cannot tell a lasting push from a tilt
    assert np.all(f[int(9.0 * rate) : int(11 * rate)] & Flag.ACC_DISTURBED)
    assert not np.any(f[int(5 * rate) : int(8 * rate)] & Flag.ACC_DISTURBED)


def test_flag_mag_disturbed_and_heading_by_gyro_only_with_a_magnet_near():
    d = synth(seconds=12.0, rate=100.0)
    mag = d["mag"].copy()
    mag[600:900] += np.array([0.0, 10.0, 20.0])  # a magnet approaches a still sensor
    f = _flags(d, mag)
    assert np.all(f[650:900] & Flag.MAG_DISTURBED)
    assert np.all(f[650:900] & Flag.HEADING_GYRO_ONLY)
    assert not np.any(f[300:590] & (Flag.MAG_DISTURBED | Flag.HEADING_GYRO_ONLY))
    assert not np.any(f[1050:] & Flag.HEADING_GYRO_ONLY)  # accepted again once it is gone


def test_flag_mag_ref_reset_for_a_lasting_new_field_keeps_heading_continuous():
    p = P.replace(mag_max_reject_s=4.0, mag_new_field_s=2.0)
    d = synth(seconds=16.0, rate=100.0, seed=8)
    other = rot.rotate(rot.conj(d["q"]), np.array([6.0, 20.0, -35.0]))  # another room: new norm, dip, heading
    mag = d["mag"].copy()
    mag[500:] = other[500:] + np.random.default_rng(0).normal(0, 0.7, other[500:].shape)
    res = run_filter(d["acc"], d["gyr"], mag, 100.0, params=p)
    resets = np.flatnonzero(res.flags & Flag.MAG_REF_RESET)
    assert len(resets) == 1 and 900 <= resets[0] <= 1100
    err = np.degrees(rot.angle_between(res.q_world_from_sensor, d["q"]))
    assert np.max(err[500:]) < 1.5  # the new field's different heading did not pull the estimate


@pytest.mark.parametrize(
    "spoil, flag",
    [
        (lambda d: d["gyr"].__setitem__((300, 0), np.nan), Flag.GYR_INVALID),
        (lambda d: d["gyr"].__setitem__((300, 1), 100.0), Flag.GYR_INVALID),  # saturated
        (lambda d: d["acc"].__setitem__(300, 0.0), Flag.ACC_INVALID),  # zero norm
        (lambda d: d["acc"].__setitem__((300, 2), np.inf), Flag.ACC_INVALID),
        (lambda d: d["acc"].__setitem__((300, 2), 200.0), Flag.ACC_INVALID),  # saturated
        (lambda d: d["mag"].__setitem__(300, np.nan), Flag.MAG_INVALID),
        (lambda d: d["mag"].__setitem__(300, 0.0), Flag.MAG_INVALID),
    ],
)
def test_bad_sample_is_flagged_and_output_stays_finite(spoil, flag):
    d = synth(seconds=4.0, rate=100.0, rate_fn=wobble)
    spoil(d)
    res = run_filter(d["acc"], d["gyr"], d["mag"], 100.0)
    assert res.flags[300] & flag
    assert not np.any(res.flags[:300] & flag) and not np.any(res.flags[301:] & flag)
    assert np.all(np.isfinite(res.q_world_from_sensor)) and np.all(np.isfinite(res.cov))
    err = np.degrees(rot.angle_between(res.q_world_from_sensor, d["q"]))
    assert np.max(err[250:350]) < 3.0


def test_time_going_backwards_gaps_and_rate_changes_are_flagged():
    d = synth(seconds=6.0, rate=100.0, rate_fn=wobble)
    t_ns = (np.arange(600) * 1e7).astype(np.int64)
    t_ns[200] = t_ns[199] - 5_000_000  # backwards: ignored
    t_ns[400:] += 300_000_000  # a 0.3 s gap before sample 400
    t_ns[500:] += np.cumsum(np.full(100, 3_000_000))  # period 13 ms from 500 on (rate change)
    res = run_filter(d["acc"], d["gyr"], d["mag"], 100.0, t_ns=t_ns)
    f = res.flags
    assert f[200] & Flag.TIME_BACKWARDS and np.array_equal(res.q_world_from_sensor[200], res.q_world_from_sensor[199])
    assert f[400] & Flag.TIME_GAP and not np.any(f[401:500] & Flag.TIME_GAP)
    assert np.all(f[501:] & Flag.RATE_CHANGE) and not np.any(f[300:400] & Flag.RATE_CHANGE)
    assert np.all(np.isfinite(res.q_world_from_sensor))
    # the covariance grew over the gap
    assert np.trace(res.cov[400]) > 5 * np.trace(res.cov[399])


def test_garbage_input_never_gives_nan_output():
    rng = np.random.default_rng(0)
    d = synth(seconds=5.0, rate=100.0, rate_fn=wobble)
    for name in ("gyr", "acc", "mag"):
        x = d[name]
        idx = rng.choice(len(x), 60, replace=False)
        x[idx[:20]] = np.nan
        x[idx[20:40]] = rng.choice([np.inf, -np.inf, 0.0, 1e6], size=(20, 1))
        x[idx[40:]] = rng.normal(0, 1e3, (20, 3))
    res = run_filter(d["acc"], d["gyr"], d["mag"], 100.0)
    assert np.all(np.isfinite(res.q_world_from_sensor)) and np.all(np.isfinite(res.cov))
    assert np.allclose(np.linalg.norm(res.q_world_from_sensor, axis=-1), 1.0)


def test_state_saved_mid_run_resumes_exactly():
    d = synth(seconds=8.0, rate=100.0, rate_fn=wobble, gyr_bias=0.004)
    g, a, m = (d[k][:, None] for k in ("gyr", "acc", "mag"))
    full_state, full = run_block(Ekf2State.initial(1, 100.0), g, a, m)
    st, first = run_block(Ekf2State.initial(1, 100.0), g[:400], a[:400], m[:400])
    restored = Ekf2State.from_dict({k: v.copy() for k, v in st.to_dict().items()})
    _, second = run_block(restored, g[400:], a[400:], m[400:])
    q = np.concatenate([first["q_world_from_sensor"], second["q_world_from_sensor"]])
    assert np.array_equal(q, full["q_world_from_sensor"])


def test_batched_sensors_equal_separate_runs():
    ds = [synth(seconds=5.0, rate=100.0, rate_fn=wobble, gyr_bias=0.002 * i, seed=i) for i in range(3)]
    stack = {k: np.stack([d[k] for d in ds], axis=1) for k in ("gyr", "acc", "mag")}
    batched = run_filter(stack["acc"], stack["gyr"], stack["mag"], 100.0)
    for i, d in enumerate(ds):
        one = run_filter(d["acc"], d["gyr"], d["mag"], 100.0)
        assert np.array_equal(batched.q_world_from_sensor[:, i], one.q_world_from_sensor)


def test_sharded_states_select_and_concat_back():
    st = Ekf2State.initial(5, 100.0)
    st.data["q"][:] = rot.from_rotvec(np.random.default_rng(0).normal(size=(5, 3)))
    a, b = st.select([0, 2, 4]), st.select([1, 3])
    back = Ekf2State.concat([a, b]).select(np.argsort([0, 2, 4, 1, 3]))
    for k in st.data:
        assert np.array_equal(back.data[k], st.data[k])


def test_missing_state_field_is_reported_by_name():
    d = Ekf2State.initial(1, 100.0).to_dict()
    del d["bg"]
    with pytest.raises(ValueError, match="bg"):
        Ekf2State.from_dict(d)


def test_field_is_north_in_enu_output():
    d = synth(seconds=3.0, rate=100.0, q0=rot.from_rotvec([0, 0, 1.0]))
    res = run_filter(d["acc"], d["gyr"], d["mag"], 100.0)
    m_world = rot.rotate(res.q_world_from_sensor[-1], d["mag"][-1])
    assert np.degrees(np.arctan2(m_world[0], m_world[1])) == pytest.approx(0.0, abs=2.0)
    assert m_world[1] == pytest.approx(FIELD_ENU[1], abs=2.0)


def test_step_packed_in_place_equals_run_block_and_pads_with_repeated_time():
    from imocap.core.fusion.ekf2 import step_packed

    d = synth(seconds=3.0, rate=100.0, rate_fn=wobble)
    g, a, m = (np.ascontiguousarray(d[k][:, None]) for k in ("gyr", "acc", "mag"))
    t = (np.arange(300) * 1e7).astype(np.int64)[:, None]
    _, ref = run_block(Ekf2State.initial(1, 100.0), g, a, m, t[:, 0])
    st = Ekf2State.initial(1, 100.0)
    X, tp = st.pack(), st.t_prev_ns.copy()
    first = step_packed(X, tp, g[:200], a[:200], m[:200], np.ascontiguousarray(t[:200]))
    # a padded row (time not advancing) changes nothing
    pad = step_packed(X, tp, g[199:200], a[199:200], m[199:200], np.ascontiguousarray(t[199:200]))
    assert pad["flags"][0, 0] & Flag.TIME_BACKWARDS
    second = step_packed(X, tp, g[200:], a[200:], m[200:], np.ascontiguousarray(t[200:]))
    q = np.concatenate([first["q_world_from_sensor"], second["q_world_from_sensor"]])
    assert np.array_equal(q, ref["q_world_from_sensor"])


def test_step_packed_refuses_a_state_it_cannot_step_through_by_pointer():
    """The kernel reads X and t_prev through raw row pointers: a strided, mis-typed or mis-sized
    state must be refused with a message, not read out of place."""
    from imocap.core.fusion.ekf2 import step_packed

    g = np.zeros((4, 2, 3))
    a = np.zeros((4, 2, 3))
    a[..., 2] = 9.81
    m = np.full((4, 2, 3), 30.0)
    st = Ekf2State.initial(2, 100.0)
    X, tp = st.pack(), st.t_prev_ns.copy()
    with pytest.raises(ValueError, match="C-contiguous float64"):
        step_packed(np.asfortranarray(X), tp, g, a, m)
    with pytest.raises(ValueError, match="the data needs"):
        step_packed(X[:1].copy(), tp[:1].copy(), g, a, m)
    with pytest.raises(ValueError, match="t_prev"):
        step_packed(X, tp.astype(np.int32), g, a, m)
    with pytest.raises(ValueError, match="t_prev"):
        step_packed(X, np.zeros(4, dtype=np.int64)[::2], g, a, m)


def _walk_1khz(mag_rate_hz: float, seconds: float = 10.0):
    from imocap.core.sim import synthesize_recording

    return synthesize_recording("walk", seconds, 1000.0, errors=False, mag_rate_hz=mag_rate_hz)


def test_half_rate_magnetometer_tracks_as_well_as_full_rate():
    """BIONIC hub: 1 kHz gyro/acc, 500 Hz field (NaN every other sample). Each field sample stands for
    2 ms; treating it as 1 ms halved every field low-pass and the convergence test, so the wrist was
    still converging (high gain) when the walk began and locked into ~20° error. Ideal signals: after
    settling (5–10 s) the median error per sensor must match the full-rate run (≤ 1.9° there) within 0.2°."""
    errs = {}
    for rate in (500.0, 1000.0):
        rec = _walk_1khz(rate)
        if rate == 500.0:
            assert np.isnan(rec.mag[1::2]).all() and np.isfinite(rec.mag[0::2]).all()
        res = run_filter(rec.acc, rec.gyr, rec.mag, rec.rate_hz, t_ns=rec.t_ns)
        err = np.degrees(rot.angle_between(res.q_world_from_sensor, rec.q_world_from_sensor))
        errs[rate] = np.median(err[5000:], axis=0)
    assert np.all(errs[1000.0] < 2.5)
    assert np.all(errs[500.0] < errs[1000.0] + 0.2), (errs[500.0], errs[1000.0])


def test_fast_path_equals_reference_with_a_half_rate_magnetometer():
    rec = _walk_1khz(500.0, seconds=3.0)
    g, a, m = rec.gyr[:, 0], rec.acc[:, 0], rec.mag[:, 0]
    ref = _reference(g, a, m, rec.rate_hz, P, rec.t_ns)
    fast = _fast(g, a, m, rec.rate_hz, P, rec.t_ns)
    assert np.max(np.abs(fast[0] - ref[0])) < 1e-9
    assert np.max(np.abs(fast[1] - ref[1])) < 1e-12
    assert np.array_equal(fast[3], ref[3])
