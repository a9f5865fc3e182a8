"""Resampling 120 → 60 Hz: smooth motion passes, jitter above the output Nyquist is removed."""

from __future__ import annotations

import numpy as np
import pytest
from mocap_helpers import smooth_motion

from imocap.core import rotations as rot
from imocap.core.body.motion import Motion
from imocap.core.mocap.load import load_motion
from imocap.core.mocap.resample import filter_rotations, lowpass_taps, resample_motion


def _jittered(m: Motion, amp_deg: float, freqs_hz=(35.0, 45.0, 55.0), seed: int = 0) -> Motion:
    """m with rotation jitter (random axes per joint, sum of sines above 30 Hz) and root jitter."""
    rng = np.random.default_rng(seed)
    t = m.times_s
    jit = np.zeros_like(m.joint_rotvec)
    for f in freqs_hz:
        axes = rng.normal(size=(24, 3))
        axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
        jit += np.radians(amp_deg) * np.sin(2 * np.pi * f * t + rng.uniform(0, 6.3))[:, None, None] * axes
    q = rot.mul(m.joint_quats(), rot.from_rotvec(jit))
    pos_jit = 0.003 * np.sin(2 * np.pi * 47.0 * t)[:, None] * np.array([1.0, 1.0, 1.0])
    return Motion(m.name, m.rate_hz, rot.as_rotvec(q), m.root_pos + pos_jit, m.offsets)


def test_smooth_motion_resampled_to_60hz_matches_a_direct_subsample():
    # 0.3–3 Hz motion is deep in the pass band (ripple < 0.1 %): 40° swings change < 0.1°.
    m = smooth_motion(T=480, amp_deg=40.0)
    r = resample_motion(m, 60.0)
    assert r.rate_hz == 60.0 and r.n_frames == 240
    err = np.degrees(rot.angle_between(r.joint_quats(), m.joint_quats()[::2]))
    assert err.max() < 0.1, err.max()
    assert np.abs(r.root_pos - m.root_pos[::2]).max() < 1e-4


def test_resampling_suppresses_jitter_that_plain_subsampling_would_alias():
    m = smooth_motion(T=480, amp_deg=40.0, seed=2)
    noisy = _jittered(m, amp_deg=1.0)  # three 1° components at 35/45/55 Hz (≤ 3° peak)
    # Away from the clip ends (point-reflected padding pins the end frames to their samples, so
    # the first and last ~half-window keep part of their jitter; see resample.py).
    M = len(lowpass_taps(120.0, 60.0)) // 2
    inner = slice(M // 2 + 1, -(M // 2 + 1))
    clean = m.joint_quats()[::2][inner]
    naive = np.degrees(rot.angle_between(noisy.joint_quats()[::2][inner], clean))
    r = resample_motion(noisy, 60.0)
    err = np.degrees(rot.angle_between(r.joint_quats()[inner], clean))
    # Subsampled, the jitter folds into 5–25 Hz at full size; the filter's stop band (60 dB from
    # 30 Hz; −69 dB at 35 Hz) leaves well under 1 % of it.
    rms_naive, rms = np.sqrt(np.mean(naive**2)), np.sqrt(np.mean(err**2))
    assert rms_naive > 1.0 and rms < 0.01 * rms_naive, (rms_naive, rms)  # measured 1.22° → 0.0013°
    root_err = np.abs(r.root_pos[inner] - m.root_pos[::2][inner]).max()
    assert root_err < 3e-5, root_err  # 3 mm at 47 Hz attenuated by ≥ 40 dB


def test_rotation_filter_is_exact_for_a_fast_spin_about_a_fixed_axis():
    # Tangent-space filtering of a constant-rate spin (900°/s, several turns) is the linear filter
    # of its angle, which a unit-DC-gain linear-phase FIR leaves unchanged — also at the ends.
    t = np.arange(240) / 120.0
    q = rot.from_rotvec(np.radians(900.0) * t[:, None] * np.array([0.0, 1.0, 0.0]))
    f = filter_rotations(q, lowpass_taps(120.0, 60.0))
    assert np.degrees(rot.angle_between(f, q)).max() < 1e-8


@pytest.mark.parametrize("rate_out", [50.0, 100.0, 240.0])
def test_non_integer_ratios_and_upsampling_keep_a_constant_rate_turn(rate_out):
    T = 241
    t = np.arange(T) / 120.0
    rv = np.zeros((T, 24, 3))
    rv[:, 0, 1] = np.radians(200.0) * t  # pelvis turning 200°/s
    m = Motion("turn", 120.0, rv, np.zeros((T, 3)), np.zeros((24, 3)))
    r = resample_motion(m, rate_out)
    expect = rot.from_rotvec(np.radians(200.0) * r.times_s[:, None] * np.array([0.0, 1.0, 0.0]))
    assert r.n_frames == int(2.0 * rate_out) + 1
    assert np.degrees(rot.angle_between(r.joint_quats()[:, 0], expect)).max() < 1e-6
    # The exp-maps stay continuous: the angle grows steadily past 180°.
    assert np.all(np.diff(r.joint_rotvec[:, 0, 1]) > 0)


def test_real_120hz_clip_resampled_to_60hz_stays_close_to_its_subsample(mocap_root):
    # Real motion is smooth at the scale of 60 Hz frames: filtering moves joints by 0.01° typically
    # and < 1° in 99 % of joint-frames (a kick: fast feet, impacts; measured 0.46°).
    rel = mocap_root / "hdm05/bk/HDM_bk_kickLFront1Reps_007_120.amc.xz"
    raw = load_motion(rel, rate_hz=None)
    r = load_motion(rel)
    assert r.rate_hz == 60.0 and r.meta["source_rate_hz"] == 120.0
    err = np.degrees(rot.angle_between(r.joint_quats(), raw.joint_quats()[: 2 * r.n_frames : 2]))
    assert np.median(err) < 0.05 and np.percentile(err, 99) < 1.0, (np.median(err), np.percentile(err, 99))
