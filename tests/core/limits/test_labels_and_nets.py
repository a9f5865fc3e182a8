"""Synthetic labels (§6.5.2) and the numpy discriminators."""

from __future__ import annotations

import numpy as np

from imocap.core.body.joints import JOINT_INDEX
from imocap.core.limits.labels import balanced_labels
from imocap.core.limits.maps import LimitMaps
from imocap.core.limits.net import JointNet, LimitNets

KNEE = JOINT_INDEX["left_knee"]


def test_labels_are_balanced_split_70_15_15_agree_with_the_maps_and_repeat_by_seed():
    maps = LimitMaps.load()
    a = balanced_labels(maps, KNEE, n=2000, seed=3)
    sizes = [len(s[1]) for s in (a.train, a.val, a.test)]
    assert sizes == [1400, 300, 300]
    y = np.concatenate([a.train[1], a.val[1], a.test[1]])
    assert y.sum() == 1000
    x = np.concatenate([a.train[0], a.val[0], a.test[0]])
    assert np.array_equal(maps.is_valid(KNEE, *x.T), y)
    b = balanced_labels(maps, KNEE, n=2000, seed=3)
    assert np.array_equal(a.train[0], b.train[0])
    assert not np.array_equal(a.train[0], balanced_labels(maps, KNEE, n=2000, seed=4).train[0])


def test_nets_round_trip_through_npz(tmp_path):
    rng = np.random.default_rng(0)
    net = JointNet(rng.normal(size=(3, 4)), rng.normal(size=4), rng.normal(size=4), 0.3)
    LimitNets({KNEE: net}).save(tmp_path / "n.npz")
    back = LimitNets.load(tmp_path / "n.npz")
    x = rng.uniform(-3, 3, (100, 3))
    np.testing.assert_allclose(back.nets[KNEE].logit(x), net.logit(x), rtol=1e-5, atol=1e-5)
    assert back.joints == (KNEE,)
