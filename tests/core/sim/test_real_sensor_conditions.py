"""The real body-worn sensors' conditions (issue 14, 5b): switch-on gyro bias, lower-body sites, floor field."""

import numpy as np
from sim_motions import lively, static_pose

from imocap.core.body.sites import LOWER_BODY_SITES
from imocap.core.sim import EarthField, ErrorConfig, synthesize_recording
from imocap.core.sim.magnetic import floor_mesh, make_environment


def test_switch_on_bias_is_in_the_gyro_bounded_and_changes_no_other_draw():
    base = ErrorConfig()
    plain = synthesize_recording(static_pose(), 2.0, 100.0, seed=3, errors=base, part="mpu9150")
    on = synthesize_recording(
        static_pose(), 2.0, 100.0, seed=3, errors=base.but(gyr_switch_on_max=0.05), part="mpu9150"
    )
    b = on.extras["truth_gyr_switch_on_bias"]
    assert b.shape == (6, 3) and "truth_gyr_switch_on_bias" not in plain.extras
    assert np.all(np.linalg.norm(b, axis=-1) <= 0.05) and np.linalg.norm(b, axis=-1).max() > 0.02
    np.testing.assert_allclose(
        on.extras["truth_bias_gyr"] - plain.extras["truth_bias_gyr"], np.broadcast_to(b, (200, 6, 3))
    )
    lsb = np.deg2rad(1.0 / 16.4)  # ±2000 °/s: one count
    assert np.abs(on.gyr - plain.gyr - b).max() <= 1.001 * lsb  # only the two roundings differ
    np.testing.assert_array_equal(on.acc, plain.acc)
    np.testing.assert_array_equal(on.mag, plain.mag)


def test_lower_body_sites_are_nine_and_feet_sit_near_the_floor():
    rec = synthesize_recording(static_pose(), 1.0, 100.0, errors=False, sites=LOWER_BODY_SITES)
    assert len(rec.sensors) == 9
    z = dict(zip(rec.sensors, rec.extras["truth_pos_world"][0, :, 2], strict=True))
    assert 0.03 < z["left_foot"] < 0.2 and 0.05 < z["left_ankle"] < 0.25 and z["pelvis"] > 0.8
    assert z["left_thigh"] > z["left_lower_leg"] > z["left_ankle"]


def test_floor_mesh_disturbs_the_feet_far_more_than_the_pelvis():
    earth = EarthField()
    pos = np.zeros((400, 2, 3))
    pos[:, :, 0] = np.linspace(0.0, 8.0, 400)[:, None]
    pos[:, 0, 2], pos[:, 1, 2] = 1.0, 0.08  # pelvis height, foot height
    d = floor_mesh(0).field(pos, np.zeros(400), earth.vector)
    near, far = np.linalg.norm(d[:, 1], axis=-1), np.linalg.norm(d[:, 0], axis=-1)
    assert far.max() < 1.5 and near.max() > 10.0
    env = make_environment("floor", 10.0, 2)
    assert [type(s).__name__ for s in env.sources] == ["IndoorField", "IndoorField"]


def test_floor_field_along_a_lively_motion_is_deterministic():
    a = synthesize_recording(lively(seconds=2.0), 2.0, 100.0, errors=False, environment="floor", seed=1)
    b = synthesize_recording(lively(seconds=2.0), 2.0, 100.0, errors=False, environment="floor", seed=1)
    np.testing.assert_array_equal(a.mag, b.mag)
