"""ASF/AMC reader: file quirks, units, the ASF axis-frame convention, unwrapped root angles."""

from __future__ import annotations

import lzma

import numpy as np
import pytest

from imocap.core import rotations as rot
from imocap.core.mocap import amc as amc_mod
from imocap.core.mocap.asf import read_asf
from imocap.core.mocap.continuity import continuous_rotvec
from imocap.core.mocap.load import find_asf, load_motion, read_source

# A two-leg ASF in the CMU layout (CRLF), bones with the CMU axis convention.
ASF = """# test skeleton\r
:version 1.10\r
:name VICON\r
:units\r
  mass 1.0\r
  length 0.45\r
  angle deg\r
:root\r
   order TX TY TZ RX RY RZ\r
   axis XYZ\r
   position 0 0 0\r
   orientation 0 0 0\r
:bonedata\r
  begin\r
     id 1\r
     name lhipjoint\r
     direction 0.6 -0.8 0\r
     length 2\r
     axis 0 0 0  XYZ\r
  end\r
  begin\r
     id 2\r
     name lfemur\r
     direction 0.34202 -0.939693 0\r
     length 7\r
     axis 0 0 20  XYZ\r
    dof rx ry rz\r
    limits (-160.0 20.0)\r
           (-70.0 70.0)\r
           (-60.0 70.0)\r
  end\r
  begin\r
     id 3\r
     name ltibia\r
     direction 0.34202 -0.939693 0\r
     length 7.5\r
     axis 0 0 20  XYZ\r
    dof rx\r
    limits (-10.0 170.0)\r
  end\r
:hierarchy\r
  begin\r
    root lhipjoint\r
    lhipjoint lfemur\r
    lfemur ltibia\r
  end\r
"""


def _write_amc(path, frames: list[str], crlf_after_first: bool = True) -> None:
    """An AMC like HDM05's: Latin-1 byte in the comment, header CRLF, first frame LF, then CRLF."""
    head = b"#!OML:ASF X:\\f\xfcr Bonn\\test.ASF\r\n:FULLY-SPECIFIED\r\n:DEGREES\r\n"
    body = b""
    for k, block in enumerate(frames):
        eol = b"\r\n" if (crlf_after_first and k > 0) else b"\n"
        body += eol.join(line.encode("ascii") for line in block.split("\n")) + eol
    path.write_bytes(lzma.compress(head + body) if path.suffix == ".xz" else head + body)


def test_amc_with_latin1_byte_and_mixed_line_endings_parses(tmp_path):
    (tmp_path / "T.asf").write_bytes(ASF.encode("ascii"))
    _write_amc(
        tmp_path / "T_01.amc.xz",
        ["1\nroot 1 2 3 10 20 30\nlfemur 5 6 7\nltibia 45", "2\nroot 1.5 2 3 -370 20 30\nlfemur 5 6 7\nltibia 50"],
    )
    asf = read_asf(find_asf(tmp_path / "T_01.amc.xz"))
    amc = amc_mod.read_amc(tmp_path / "T_01.amc.xz", asf)
    assert amc.n_frames == 2
    np.testing.assert_array_equal(amc.values["root"][1], [1.5, 2, 3, -370, 20, 30])
    np.testing.assert_array_equal(amc.values["ltibia"][:, 0], [45, 50])
    assert set(asf.bones) == {"lhipjoint", "lfemur", "ltibia"} and asf.bones["ltibia"].dofs == ("rx",)


def test_asf_units_give_the_statures_the_data_readme_states(mocap_root):
    # README: zero-pose height (toe to end of head bone) bd 1.59, bk 1.76, dg 1.66 m; CMU 1.54-1.63 m.
    # Two decimals are given, so ±5 mm; this checks units (×0.0254/0.45) and the bone chain.
    for actor, h in {"bd": 1.59, "bk": 1.76, "dg": 1.66}.items():
        asf = read_asf(mocap_root / "hdm05" / actor / f"HDM_{actor}.asf.xz")
        assert abs(asf.zero_pose_height_m() - h) < 0.005, actor
        assert asf.units_to_m == pytest.approx(0.056444, abs=1e-6)
    for subject in ("01", "02", "10", "13", "14", "16"):
        h = read_asf(mocap_root / "cmu_amc" / subject / f"{subject}.asf.xz").zero_pose_height_m()
        assert 1.535 < h < 1.635, subject


def test_knee_flexion_about_the_asf_axis_frame_swings_the_shank_backwards(tmp_path):
    # ltibia's dof frame is the world turned 20° about z (axis 0 0 20): +90° rx is a rotation about
    # (cos20, sin20, 0), which takes the shank direction (sin20, -cos20, 0) to -z (backwards).
    (tmp_path / "T.asf").write_bytes(ASF.encode("ascii"))
    _write_amc(tmp_path / "T_01.amc", ["1\nroot 0 0 0 0 0 0\nlfemur 0 0 0\nltibia 90"])
    asf = read_asf(tmp_path / "T.asf")
    amc = amc_mod.read_amc(tmp_path / "T_01.amc", asf)
    _, start, end = amc_mod.forward_kinematics(asf, amc)
    # The direction is written to 6 digits (0.34202), hence 1e-5 units.
    np.testing.assert_allclose(end["ltibia"][0] - start["ltibia"][0], [0, 0, -7.5], atol=1e-5)
    # The quaternion path (used for mapping) agrees with the matrix kinematics.
    src = amc_mod.source_motion(asf, amc)
    np.testing.assert_allclose(src.joint_positions()[0, src.skeleton.index("ltibia")], start["ltibia"][0], atol=1e-12)


def test_unwrapped_root_angles_are_the_same_rotations_as_wrapped_ones(tmp_path):
    (tmp_path / "T.asf").write_bytes(ASF.encode("ascii"))
    # Root turning about x through several turns, written unwrapped (-2443° style) ...
    ang = np.linspace(-2443.12, -1000.0, 60)
    frames = [f"{k + 1}\nroot 0 0 0 {a:.5f} -6.1 198.7\nlfemur 0 0 0\nltibia 0" for k, a in enumerate(ang)]
    wrapped = [
        f"{k + 1}\nroot 0 0 0 {(a + 180) % 360 - 180:.5f} -6.1 198.7\nlfemur 0 0 0\nltibia 0" for k, a in enumerate(ang)
    ]
    _write_amc(tmp_path / "U_01.amc", frames)
    _write_amc(tmp_path / "W_01.amc", wrapped)
    asf = read_asf(tmp_path / "T.asf")
    qu = amc_mod.source_motion(asf, amc_mod.read_amc(tmp_path / "U_01.amc", asf)).q_world_from_joint[:, 0]
    qw = amc_mod.source_motion(asf, amc_mod.read_amc(tmp_path / "W_01.amc", asf)).q_world_from_joint[:, 0]
    assert np.degrees(rot.angle_between(qu, qw)).max() < 1e-9
    # ... and the exp-maps we store are continuous: steps of 24.5° per frame stay 24.5°, not 360° jumps.
    rv = continuous_rotvec(rot.from_euler(np.radians(np.stack([np.zeros(60), np.zeros(60), ang], -1)), "XYZ"))
    assert np.abs(np.diff(np.linalg.norm(rv, axis=-1))).max() < np.radians(25.0)


def test_real_unwrapped_root_clip_has_continuous_rotations(mocap_root):
    # README: HDM_bk_lieDownFloor_010 has root rx = -2443°. At 120 Hz a body turns < 6° per frame.
    path = mocap_root / "hdm05/bk/HDM_bk_lieDownFloor_010_120.amc.xz"
    src = read_source(path)
    q = src.q_world_from_joint[:, 0]
    assert np.degrees(rot.angle_between(q[1:], q[:-1])).max() < 6.0
    m = load_motion(path, rate_hz=None)
    assert np.linalg.norm(np.diff(m.joint_rotvec[:, 0], axis=0), axis=-1).max() < np.radians(6.0)
