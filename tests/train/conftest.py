"""Fixtures for the training tests: a tiny fake builder output (random orientations)."""

from __future__ import annotations

import numpy as np
import pytest


def fake_split(path, lens=(90, 40, 350), seed=0):
    rng = np.random.default_rng(seed)
    n = int(sum(lens))
    q = rng.standard_normal((n, 6, 4)).astype(np.float32)
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    # smooth-ish targets that depend on the inputs, so that a model can learn something
    jr = (0.3 * rng.standard_normal((n, 24, 3))).astype(np.float32)
    starts = np.concatenate([[0], np.cumsum(lens)[:-1]]).astype(np.int64)
    np.savez(
        path,
        joint_rotvec=jr,
        q_world_from_sensor=q,
        q_world_from_sensor_aug=q,
        yaw_error=np.zeros((n, 6), np.float32),
        seq_start=starts,
        seq_len=np.array(lens, np.int64),
        seq_name=np.array([f"s{i}" for i in range(len(lens))]),
        seq_source=np.array(["procedural"] * len(lens)),
        sensors=np.array(["left_wrist", "right_wrist", "left_lower_leg", "right_lower_leg", "head", "pelvis"]),
    )
    return path


@pytest.fixture
def fake_build(tmp_path):
    fake_split(tmp_path / "train.npz", seed=0)
    fake_split(tmp_path / "val.npz", lens=(70, 130), seed=1)
    return tmp_path
