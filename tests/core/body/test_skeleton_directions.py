"""Rest segment directions of the T-pose (used by mocap mapping to derive rest corrections)."""

import numpy as np

from imocap.core.body.joints import JOINT_INDEX, PARENTS
from imocap.core.body.skeleton import LEAF_DIRECTIONS, rest_directions, rest_offsets, segment_child


def test_rest_directions_point_along_each_segment_of_the_tpose():
    d = rest_directions()
    off = rest_offsets(1.6)
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1.0, atol=1e-12)
    for j in range(24):
        c = segment_child(j)
        if c is None:
            continue
        assert PARENTS[c] == j
        np.testing.assert_allclose(d[j], off[c] / np.linalg.norm(off[c]), atol=1e-12)
    # T-pose: thighs and shanks straight down, arms out along ±x, spine up, toes forward.
    np.testing.assert_allclose(d[JOINT_INDEX["left_knee"]], [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(d[JOINT_INDEX["left_elbow"]], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(d[JOINT_INDEX["right_shoulder"]], [-1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(d[JOINT_INDEX["spine3"]], [0, 1, 0], atol=1e-12)
    assert set(LEAF_DIRECTIONS) == {n for n in LEAF_DIRECTIONS if segment_child(JOINT_INDEX[n]) is None}
    np.testing.assert_allclose(d[JOINT_INDEX["left_foot"]], [0, 0, 1], atol=1e-12)
