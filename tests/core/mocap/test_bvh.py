"""BVH reader and writer: channel order semantics, exact round trips, header quirks, dance rules."""

from __future__ import annotations

import numpy as np
import pytest
from mocap_helpers import smooth_motion

from imocap.core import rotations as rot
from imocap.core.body.kinematics import motion_kinematics
from imocap.core.mocap.bvh import Bvh, format_bvh, motion_to_bvh, parse_bvh, read_bvh, write_bvh
from imocap.core.mocap.load import load_motion

TWO_JOINTS = """HIERARCHY\r
ROOT hip\r
{\r
  OFFSET 0 0 0\r
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\r
  JOINT arm\r
  {\r
    OFFSET 10 0 0\r
    CHANNELS 3 Zrotation Xrotation Yrotation\r
    End Site\r
    {\r
      OFFSET 5 0 0\r
    }\r
  }\r
}\r
MOTION\r
Frames:\t2\r
Frame Time:\t0.00833333\r
1 2 3 0 0 0 90 0 0
1 2 3 0 0 0 30 40 50
"""


def test_rotation_channels_compose_in_the_order_listed():
    b = parse_bvh(TWO_JOINTS)
    assert b.n_frames == 2 and b.channels[1] == ("Zrotation", "Xrotation", "Yrotation")
    q, p = b.forward_kinematics()
    # Frame 0: Zrotation 90 on 'arm' turns its end site (5, 0, 0) to (0, 5, 0) around (11, 2, 3).
    end0 = p[0, 1] + rot.rotate(q[0, 1], b.end_sites[1])
    np.testing.assert_allclose(end0, [11, 7, 3], atol=1e-12)
    # Frame 1: R = Rz(30)·Rx(40)·Ry(50) (BVH lists the outermost rotation first).
    a = np.radians([30, 40, 50])
    Rz = rot.to_matrix(rot.from_rotvec([0, 0, a[0]]))
    Rx = rot.to_matrix(rot.from_rotvec([a[1], 0, 0]))
    Ry = rot.to_matrix(rot.from_rotvec([0, a[2], 0]))
    np.testing.assert_allclose(rot.to_matrix(q[1, 1]), Rz @ Rx @ Ry, atol=1e-12)


def test_tab_after_frames_and_crlf_and_frame_time_are_read():
    b = parse_bvh(TWO_JOINTS)
    assert b.frame_time == 0.00833333 and b.values.shape == (2, 9)
    np.testing.assert_array_equal(b.values[0, :3], [1, 2, 3])


def test_bvh_written_and_read_back_is_identical(tmp_path):
    rng = np.random.default_rng(1)
    b = parse_bvh(TWO_JOINTS)
    b.values = rng.uniform(-720, 720, size=(50, 9))  # unwrapped angles survive as written
    write_bvh(tmp_path / "x.bvh", b)
    c = read_bvh(tmp_path / "x.bvh")
    # Default writing is exact (shortest round-trip repr); the issue asks for 1e-6.
    np.testing.assert_array_equal(c.values, b.values)
    np.testing.assert_array_equal(c.offsets, b.offsets)
    assert c.names == b.names and c.parents == b.parents and c.channels == b.channels and c.frame_time == b.frame_time
    # Fixed decimals (6) still round-trip to the last printed digit.
    write_bvh(tmp_path / "y.bvh.xz", b, decimals=6)
    np.testing.assert_allclose(read_bvh(tmp_path / "y.bvh.xz").values, b.values, atol=5e-7)


@pytest.mark.parametrize("order", ["ZXY", "ZYX", "XYZ", "YZX", "XZY", "YXZ"])
def test_motion_written_as_bvh_reads_back_within_1e6(tmp_path, order):
    m = smooth_motion(T=60, amp_deg=170.0, seed=3)  # large angles, near gimbal lock at times
    write_bvh(tmp_path / "m.bvh", motion_to_bvh(m, order=order))
    r = load_motion(tmp_path / "m.bvh", rate_hz=None)
    assert r.meta["mapping"] == "imocap_bvh" and r.rate_hz == pytest.approx(m.rate_hz, rel=1e-12)
    assert np.degrees(rot.angle_between(r.joint_quats(), m.joint_quats())).max() < np.degrees(1e-6)
    np.testing.assert_allclose(r.root_pos, m.root_pos, atol=1e-6)
    np.testing.assert_allclose(r.offsets, m.offsets, atol=1e-6)
    np.testing.assert_allclose(motion_kinematics(r)[1], motion_kinematics(m)[1], atol=1e-6)


def test_format_rejects_joints_not_numbered_depth_first():
    b = parse_bvh(TWO_JOINTS)
    bad = Bvh(["a", "b", "c"], [-1, 0, 0], np.zeros((3, 3)), [(), (), ()], {}, 0.01, np.zeros((1, 0)))
    format_bvh(bad)  # siblings in order are fine
    with pytest.raises(ValueError, match="depth-first"):
        format_bvh(Bvh(["a", "b", "c", "d"], [-1, 0, 0, 1], np.zeros((4, 3)), [()] * 4, {}, 0.01, np.zeros((1, 0))))
    assert b.n_frames == 2


def test_salsa_is_read_at_60_hz_and_the_added_tpose_frame_is_dropped(mocap_root):
    salsa = mocap_root / "cmu_dance_bvh/salsa/01.bvh.xz"
    raw = read_bvh(salsa)
    assert raw.rate_hz == pytest.approx(120.0, rel=1e-4)  # the header's (wrong) rate
    m = load_motion(salsa, rate_hz=None)
    assert m.rate_hz == 60.0 and m.n_frames == raw.n_frames - 1 and m.meta["skipped_frames"] == 1
    # The first kept frame is the first motion row, not the T-pose (root rotation 0,0,0 in the file).
    assert np.all(raw.values[0, 3:6] == 0) and np.any(raw.values[1, 3:6] != 0)
    indian = load_motion(mocap_root / "cmu_dance_bvh/indian/04.bvh.xz", rate_hz=None)
    assert indian.rate_hz == 120.0
    # Resampled to 60 Hz, a 60 Hz salsa file is unchanged, frame for frame.
    np.testing.assert_array_equal(load_motion(salsa).joint_rotvec, m.joint_rotvec)
