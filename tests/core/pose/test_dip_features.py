"""The DIP-style baseline's input (features kind 'dip'): shape, root-relativity, the accelerations' frame."""

import numpy as np
import pytest

from imocap.core import rotations as rot
from imocap.core.body.sites import SENSOR_NAMES
from imocap.core.pose import features

ROOT = SENSOR_NAMES.index("pelvis")


def _inputs(seed=0, T=20):
    rng = np.random.default_rng(seed)
    return rot.normalize(rng.standard_normal((T, 6, 4))), rng.standard_normal((T, 6, 3))


def test_shape_and_columns():
    q, acc = _inputs()
    x = features.model_inputs(q, "dip", SENSOR_NAMES, acc_world=acc)
    assert x.shape == (20, 60) == (20, features.n_inputs("dip"))
    assert x.dtype == np.float32
    R = rot.to_matrix(features.root_relative(q, SENSOR_NAMES))
    assert np.allclose(x[:, :45], R.reshape(20, 45), atol=1e-6)  # root-relative matrices, row-major
    assert features.n_inputs("6param") == 30


def test_invariant_to_the_world_frame_and_to_a_common_acceleration():
    """DIP normalises by the root: turning the world (orientations and accelerations alike) or adding
    the same acceleration to every sensor (the root's own translation) changes nothing."""
    q, acc = _inputs(1)
    x = features.dip_inputs(q, acc, SENSOR_NAMES)
    turn = rot.normalize(np.array([0.3, -0.5, 0.8, 0.1]))
    x_turned = features.dip_inputs(rot.mul(turn, q), rot.rotate(turn, acc) + np.array([1.0, -2.0, 9.81]))
    assert np.allclose(x, x_turned, atol=1e-5)


def test_acceleration_is_expressed_in_the_root_frame():
    """A sensor accelerating along the root's own first axis reads that axis whatever the root's
    world orientation (on the root's ENU-like axes: SMPL x → −x)."""
    q, _ = _inputs(2, T=5)
    acc = np.zeros((5, 6, 3))
    acc[:, 0] = rot.rotate(q[:, ROOT], np.array([2.0, 0.0, 0.0]))  # left wrist, along the root's x
    x = features.dip_inputs(q, acc, SENSOR_NAMES)
    a = x[:, 45:].reshape(5, 5, 3) * features.ACC_SCALE
    assert np.allclose(a[:, 0], [-2.0, 0.0, 0.0], atol=1e-5)
    assert np.allclose(a[:, 1:], 0.0, atol=1e-6)


def test_dip_without_accelerations_is_a_clear_error():
    q, acc = _inputs()
    with pytest.raises(features.FeatureError, match="accelerations"):
        features.model_inputs(q, "dip", SENSOR_NAMES)
    with pytest.raises(features.FeatureError, match="acc_world"):
        features.dip_inputs(q, acc[:, :5], SENSOR_NAMES)
