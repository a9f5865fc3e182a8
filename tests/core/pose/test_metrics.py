"""Pose metrics on constructed cases: known errors give known MPJAE, coverage, Spearman, SIP/angular error."""

from __future__ import annotations

import numpy as np
import pytest

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_INDEX, MAJOR_JOINTS
from imocap.core.body.skeleton import rest_offsets
from imocap.core.pose import metrics

T = 50


def _truth(seed=0):
    rng = np.random.default_rng(seed)
    y = np.zeros((T, 24, 3))
    y[:, list(MAJOR_JOINTS)] = rng.normal(0, 0.4, (T, len(MAJOR_JOINTS), 3))
    return y


def _rotated(y, joints, deg, axis=(0.0, 0.0, 1.0)):
    """y with each listed joint's rotation followed by a rotation of ``deg`` about ``axis``."""
    out = y.copy()
    d = rot.from_rotvec(np.radians(deg) * np.asarray(axis))
    for j in joints:
        out[:, j] = rot.as_rotvec(rot.mul(rot.from_rotvec(y[:, j]), d))
    return out


def test_groups_are_the_thesis_table_7_1_groups_and_cover_the_15_joints():
    names = {g: set(v) for g, v in metrics.GROUPS.items()}
    assert names["distal"] == {"left_hip", "right_hip", "left_shoulder", "right_shoulder"}
    assert names["tracking"] == {"left_knee", "right_knee", "left_elbow", "right_elbow", "head"}
    assert names["other"] == {"spine1", "spine2", "spine3", "neck", "left_collar", "right_collar"}
    assert sorted(sum(metrics.GROUP_JOINTS.values(), [])) == sorted(MAJOR_JOINTS)


def test_groups_match_the_training_metrics():
    from imocap.train import metrics as train_metrics  # numpy only, no torch

    assert {g: set(v) for g, v in train_metrics.GROUPS.items()} == {g: set(v) for g, v in metrics.GROUPS.items()}


def test_known_rotation_errors_give_known_mpjae_per_group():
    y = _truth()
    mu = y
    for g, deg in (("distal", 12.0), ("tracking", 6.0), ("other", 8.0)):
        mu = _rotated(mu, metrics.GROUP_JOINTS[g], deg)
    e = metrics.mpjae_deg(mu, y)
    assert e["distal"] == pytest.approx(12.0, abs=1e-6)
    assert e["tracking"] == pytest.approx(6.0, abs=1e-6)
    assert e["other"] == pytest.approx(8.0, abs=1e-6)
    assert e["all15"] == pytest.approx((4 * 12 + 5 * 6 + 6 * 8) / 15, abs=1e-6)


def test_coverage_counts_components_within_one_sigma():
    y = np.zeros((T, 24, 3))
    mu = y.copy()
    j = list(MAJOR_JOINTS)
    err = np.full((T, 15, 3), 0.1)
    err[::2, :, 0] = 0.3  # component x of every joint on every other frame: 1/6 of all components beyond σ
    mu[:, j] = err
    sigma = np.full_like(y, 0.2)
    s = metrics.sigma_calibration(mu, sigma, y)
    assert s["within_1sigma"] == pytest.approx(5 / 6)
    assert s["within_2sigma"] == pytest.approx(1.0)
    assert s["mean_sigma_deg"] == pytest.approx(np.degrees(0.2))


def test_spearman_is_one_for_sigma_ranked_as_the_error_and_minus_one_reversed():
    rng = np.random.default_rng(1)
    y = np.zeros((T, 24, 3))
    mu = y.copy()
    mu[:, list(MAJOR_JOINTS)] = rng.uniform(0.01, 0.5, (T, 15, 3))
    assert metrics.sigma_calibration(mu, 2 * np.abs(mu), y)["spearman"] == pytest.approx(1.0)
    assert metrics.sigma_calibration(mu, 1 / (np.abs(mu) + 1e-3), y)["spearman"] == pytest.approx(-1.0)


def test_spearman_matches_scipy_with_ties():
    from scipy.stats import spearmanr

    rng = np.random.default_rng(2)
    a = rng.integers(0, 5, 300).astype(float)
    b = a + rng.normal(0, 2, 300)
    assert metrics.spearman(a, b) == pytest.approx(spearmanr(a, b).statistic, abs=1e-12)


def test_sip_and_angular_error_follow_the_chain_and_skip_ignored_joints():
    y = _truth()
    off = rest_offsets()
    mu = _rotated(y, [JOINT_INDEX["left_hip"]], 10.0)
    tp = metrics.transpose_metrics(mu, y, off, 60.0)
    # the left hip's global rotation is off by 10°, and so are its descendants: knee, ankle, foot (4 of 24)
    assert tp["sip_err_deg"] == pytest.approx(10.0 / 4, abs=1e-6)
    assert tp["ang_err_deg"] == pytest.approx(4 * 10.0 / 24, abs=1e-6)
    # errors on ignored joints (wrist, pelvis) change nothing
    wrist = _rotated(y, [JOINT_INDEX["left_wrist"], 0], 30.0)
    tw = metrics.transpose_metrics(wrist, y, off, 60.0)
    assert tw["ang_err_deg"] == pytest.approx(0.0, abs=1e-9) and tw["pos_err_cm"] == pytest.approx(0.0, abs=1e-9)


def test_jitter_is_zero_for_a_still_pose_and_scales_with_rate_cubed():
    y = np.repeat(_truth()[:1], T, axis=0)
    tp = metrics.transpose_metrics(y, y, rest_offsets(), 60.0)
    assert tp["jitter_m_s3"] == pytest.approx(0.0, abs=1e-9)
    shaky = y.copy()
    shaky[::2, JOINT_INDEX["left_elbow"]] += 0.05
    j60 = metrics.transpose_metrics(shaky, y, rest_offsets(), 60.0)["jitter_m_s3"]
    j30 = metrics.transpose_metrics(shaky, y, rest_offsets(), 30.0)["jitter_m_s3"]
    assert j60 > 0 and j60 / j30 == pytest.approx(8.0)


def test_sequences_pool_frames_for_mpjae_and_weight_transpose_metrics_by_frames():
    y = _truth()
    a = _rotated(y, list(MAJOR_JOINTS), 10.0)
    b = _rotated(y[:10], list(MAJOR_JOINTS), 20.0)
    off = rest_offsets()
    r = metrics.evaluate_sequences([(a, None, y, off, 60.0), (b, None, y[:10], off, 60.0)])
    assert r["frames"] == T + 10 and "sigma" not in r
    assert r["mpjae_deg"]["all15"] == pytest.approx((T * 10 + 10 * 20) / (T + 10), abs=1e-6)
    sa = metrics.transpose_metrics(a, y, off, 60.0)["sip_err_deg"]
    sb = metrics.transpose_metrics(b, y[:10], off, 60.0)["sip_err_deg"]
    assert r["transpose"]["sip_err_deg"] == pytest.approx((T * sa + 10 * sb) / (T + 10))
