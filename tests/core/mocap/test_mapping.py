"""Mapping source skeletons onto our body: exact kinematics, rest corrections, mapping files."""

from __future__ import annotations

import json

import numpy as np
import pytest
from mocap_helpers import smooth_motion
from synthetic_asf import amc_text, asf_text

from imocap.core import rotations as rot
from imocap.core.body.joints import JOINT_INDEX, JOINT_NAMES, PARENTS
from imocap.core.body.kinematics import motion_kinematics
from imocap.core.mocap import amc as amc_mod
from imocap.core.mocap.asf import read_asf
from imocap.core.mocap.bvh import Bvh, motion_to_bvh, read_bvh, write_bvh
from imocap.core.mocap.datasets import data_dir
from imocap.core.mocap.load import load_motion, read_skeleton, read_source
from imocap.core.mocap.mapping import (
    MappingError,
    apply_mapping,
    derive_corrections,
    find_mapping,
    load_mapping,
    position_residual,
    shipped_mappings,
)


def test_cmu_clip_on_our_kinematics_matches_the_asf_kinematics_within_1mm(mocap_root):
    # Offsets from the ASF's own bones (no retargeting), the clip's own rate: our forward kinematics
    # must put every SMPL joint where the ASF/AMC reader's matrix kinematics puts its bone start.
    for rel, asf_rel in [
        ("cmu_amc/01/01_01.amc.xz", "cmu_amc/01/01.asf.xz"),
        ("hdm05/bd/HDM_bd_rotateArmsBothBackward1Reps_001_120.amc.xz", "hdm05/bd/HDM_bd.asf.xz"),
    ]:
        asf = read_asf(mocap_root / asf_rel)
        amc = amc_mod.read_amc(mocap_root / rel, asf)
        _, start, end = amc_mod.forward_kinematics(asf, amc)
        m = load_motion(mocap_root / rel, rate_hz=None)
        mapping = load_mapping("cmu_asf")
        _, pos = motion_kinematics(m)
        for j, n in enumerate(JOINT_NAMES):
            p = mapping.joints[n].pos
            ref = end[p[:-4]] if p.endswith(".end") else start[p]
            err = np.linalg.norm(pos[:, j] - ref * asf.units_to_m, axis=-1).max()
            assert err < 1e-3, (rel, n, err)  # the 1 mm; measured ~1e-14 m
    assert m.n_frames == amc.n_frames and m.rate_hz == 120.0


def test_synthetic_cmu_layout_on_our_kinematics_matches_the_asf_kinematics(tmp_path):
    # The same check without the shared data: a CMU-layout skeleton with random poses (±50° on
    # every dof, root angles up to ±700°) through the shipped cmu_asf mapping.
    (tmp_path / "99.asf").write_text(asf_text(), newline="")
    (tmp_path / "99_01.amc").write_text(amc_text(T=30), newline="")
    asf = read_asf(tmp_path / "99.asf")
    _, start, end = amc_mod.forward_kinematics(asf, amc_mod.read_amc(tmp_path / "99_01.amc", asf))
    m = load_motion(tmp_path / "99_01.amc", rate_hz=None)
    assert m.meta["mapping"] == "cmu_asf"
    mapping = load_mapping("cmu_asf")
    _, pos = motion_kinematics(m)
    for j, n in enumerate(JOINT_NAMES):
        p = mapping.joints[n].pos
        ref = end[p[:-4]] if p.endswith(".end") else start[p]
        assert np.linalg.norm(pos[:, j] - ref * asf.units_to_m, axis=-1).max() < 1e-9, n


@pytest.mark.parametrize("rel", ["cmu_bvh/09/09_12.bvh.xz", "cmu_dance_bvh/martial/03.bvh.xz"])
def test_bvh_clip_on_our_kinematics_matches_the_bvh_kinematics_within_1mm(mocap_root, rel):
    b = read_bvh(mocap_root / rel)
    _, bpos = b.forward_kinematics()
    m = load_motion(mocap_root / rel, rate_hz=None, skip_frames=0)
    mapping = find_mapping(b.source_skeleton())
    _, pos = motion_kinematics(m)
    idx = {n: i for i, n in enumerate(b.names)}
    for j, n in enumerate(JOINT_NAMES):
        p = mapping.joints[n].pos
        if p.endswith(".end"):
            k = idx[p[:-4]]
            q, _ = b.forward_kinematics()
            ref = bpos[:, k] + rot.rotate(q[:, k], b.end_sites[k])
        else:
            ref = bpos[:, idx[p]]
        err = np.linalg.norm(pos[:, j] - ref * mapping.units_to_m, axis=-1).max()
        assert err < 1e-3, (n, err)


def _zero_pose_source():
    asf = read_asf(data_dir() / "mocap/cmu_amc/01/01.asf.xz")
    values = {"root": np.zeros((1, 6)), **{b: np.zeros((1, len(x.dofs))) for b, x in asf.bones.items() if x.dofs}}
    return asf, amc_mod.source_motion(asf, amc_mod.Amc(np.array([1]), values))


def test_asf_zero_pose_becomes_20_degree_hip_abduction_on_our_tpose(mocap_root):
    # The ASF zero pose has the legs 20° outward; our T-pose has them straight down, so the same
    # pose on our body is the hips abducted by 20° (left about +z, right about -z), knees straight,
    # and the arms still straight out along ±x (their ASF rest direction is ours).
    _, src = _zero_pose_source()
    m = apply_mapping(src, load_mapping("cmu_asf"))
    rv = np.degrees(m.joint_rotvec[0])
    np.testing.assert_allclose(rv[JOINT_INDEX["left_hip"]], [0, 0, 20], atol=1e-3)
    np.testing.assert_allclose(rv[JOINT_INDEX["right_hip"]], [0, 0, -20], atol=1e-3)
    for n in ("left_knee", "right_knee", "pelvis"):
        assert np.linalg.norm(rv[JOINT_INDEX[n]]) < 1e-3, n
    q_world, _ = motion_kinematics(m)
    for n in ("left_shoulder", "left_elbow", "left_wrist", "right_shoulder", "right_elbow", "right_wrist"):
        assert np.degrees(rot.angle(q_world[0, JOINT_INDEX[n]])) < 1e-3, n


def _segment_dirs(pos, pairs):
    d = np.stack([pos[:, c] - pos[:, p] for p, c in pairs], 1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


@pytest.mark.parametrize("rel", ["cmu_amc/16/16_15.amc.xz", "cmu_bvh/06/06_12.bvh.xz", "cmu_dance_bvh/salsa/02.bvh.xz"])
def test_retargeted_limbs_point_where_the_source_limbs_point(mocap_root, rel):
    # The rest corrections make each limb of our body (our segment lengths) point along the source
    # limb, frame by frame: thighs, shanks, upper arms, forearms, spine and neck segments.
    limbs = ["left_knee", "left_ankle", "right_knee", "right_ankle", "left_elbow", "left_wrist", "right_elbow"]
    limbs += ["right_wrist", "spine2", "spine3", "head"]
    src = load_motion(mocap_root / rel, rate_hz=None)
    # Zero-length source segments have no direction (the dance set's spine3 sits on its chest).
    pairs = [
        (PARENTS[JOINT_INDEX[n]], JOINT_INDEX[n]) for n in limbs if np.linalg.norm(src.offsets[JOINT_INDEX[n]]) > 0
    ]
    ours = load_motion(mocap_root / rel, rate_hz=None, height_m=1.80)
    cos = np.sum(_segment_dirs(motion_kinematics(src)[1], pairs) * _segment_dirs(motion_kinematics(ours)[1], pairs), -1)
    dev = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    assert dev.max() < 1e-4, dev.max(axis=0)


def test_new_skeleton_is_supported_by_a_mapping_file_alone(tmp_path):
    # A z-up skeleton (x forward, y left) with other joint names, in millimetres: written as BVH,
    # read with nothing but a JSON mapping, it gives back the motion.
    m = smooth_motion(T=40, seed=5)
    A = np.array([[0.0, 0, 1], [1, 0, 0], [0, 1, 0]])  # v_src = A v_smpl
    b = motion_to_bvh(m, order="ZYX", units_per_m=1000.0)
    qA = rot.from_matrix(A)
    gq, gp = b.forward_kinematics()
    names = [f"Bone_{n}" for n in b.names]
    local = b.local_rotations()
    local_src = rot.mul(rot.mul(qA, local), rot.conj(qA))
    eul = np.degrees(rot.as_euler(local_src, "ZYX"))
    vals = np.concatenate([(A @ b.values[:, :3].T).T, eul.reshape(len(eul), -1)], 1)
    src_bvh = Bvh(
        names, b.parents, b.offsets @ A.T, b.channels, {k: A @ v for k, v in b.end_sites.items()}, b.frame_time, vals
    )
    write_bvh(tmp_path / "zup.bvh", src_bvh)
    with open(load_mapping("imocap_bvh").path) as f:
        doc = json.load(f)
    doc.update(name="zup_test", identify_by=["Bone_pelvis"], units_to_m=0.001, axes_smpl_from_source=A.T.tolist())
    doc["joints"] = {n: {"rot": f"Bone_{n}", "pos": f"Bone_{n}", "aim": None} for n in JOINT_NAMES}
    (tmp_path / "zup.json").write_text(json.dumps(doc))
    r = load_motion(tmp_path / "zup.bvh", rate_hz=None, mapping=tmp_path / "zup.json")
    assert np.degrees(rot.angle_between(r.joint_quats(), m.joint_quats())).max() < 1e-6
    np.testing.assert_allclose(r.root_pos, m.root_pos, atol=1e-9)
    np.testing.assert_allclose(r.offsets, m.offsets, atol=1e-9)
    assert gq.shape[1] == 24 and gp.shape[1] == 24


def test_a_mapping_that_does_not_fit_is_rejected_naming_the_joint(mocap_root):
    asf, src = _zero_pose_source()
    good = load_mapping("cmu_asf")
    # Femur mapped to the humerus: its rest direction is 90°+ away from the reference.
    joints = dict(good.joints)
    joints["left_hip"] = type(joints["left_hip"])("lhumerus", "lhumerus", "lradius", joints["left_hip"].rest_correction)
    bad = type(good)(**{**good.__dict__, "joints": joints})
    with pytest.raises(MappingError, match="left_hip"):
        derive_corrections(bad, asf.source_skeleton())
    # A skeleton without the mapping's joints (our own BVH read with the ASF mapping).
    with pytest.raises(MappingError, match="lacks"):
        apply_mapping(motion_to_bvh(smooth_motion(T=3)).source_motion(), good)


def test_shipped_mappings_are_picked_by_joint_names_and_their_corrections_are_reproducible(mocap_root):
    picks = {
        "cmu_amc/02/02.asf.xz": "cmu_asf",
        "hdm05/dg/HDM_dg.asf.xz": "cmu_asf",
        "cmu_bvh/06/06_13.bvh.xz": "cmu_bvh31",
        "cmu_dance_bvh/indian/06.bvh.xz": "daz_dance_bvh",
    }
    for rel, name in picks.items():
        assert find_mapping(read_skeleton(mocap_root / rel)).name == name
    assert find_mapping(motion_to_bvh(smooth_motion(T=2)).source_skeleton()).name == "imocap_bvh"
    for m in shipped_mappings():
        if m.reference_skeleton is None:
            continue
        K = derive_corrections(m, read_skeleton(data_dir() / m.reference_skeleton))
        # Stored with 6 decimals by `python -m imocap.core.mocap derive`.
        assert np.degrees(rot.angle_between(K, m.stored_corrections())).max() < 1e-3, m.name


def test_every_shipped_mapping_reproduces_source_positions_on_a_real_clip(mocap_root):
    for rel in ["cmu_amc/10/10_04.amc.xz", "cmu_bvh/05/05_03.bvh.xz", "cmu_dance_bvh/indian/07.bvh.xz"]:
        src = read_source(mocap_root / rel)
        mapping = find_mapping(src.skeleton)
        m = apply_mapping(src, mapping)
        assert position_residual(src, m, mapping).max() < 1e-6, rel
