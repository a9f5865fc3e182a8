"""MVNX import: a file written from the simulator's truth comes back as the same sensor orientations
(ENU) and specific forces; anatomy accepts it; our joint angles match the file's on it."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mvnx_synth import truth, write_mvnx  # noqa: E402

from imocap.bench.mvnx import compare  # noqa: E402
from imocap.core import rotations as rot  # noqa: E402
from imocap.core.anatomy.offline import run_anatomy  # noqa: E402
from imocap.core.body.sites import SENSOR_NAMES  # noqa: E402
from imocap.core.mvnx.convert import import_mvnx, sensor_arrays  # noqa: E402
from imocap.core.mvnx.labels import MVN_SITES  # noqa: E402
from imocap.core.mvnx.reader import MvnxError, read_mvnx  # noqa: E402


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("mvnx")
    return {v: write_mvnx(d / f"synthetic_v{v}.mvnx", version=v) for v in ("3", "4")}


@pytest.mark.parametrize("version", ["3", "4"])
def test_import_gives_back_the_true_sensor_orientations_in_enu_and_specific_force(files, version):
    m = read_mvnx(files[version])
    assert m.version == version and m.frame_rate == 60.0
    a = sensor_arrays(m)
    t_ns, q_true, acc_true, _ = truth()
    assert [str(s) for s in a["sensors"]] == [s.name for s in MVN_SITES]
    # 9 significant digits in the file: orientations within 1e-6 rad, forces within 1e-5 m/s²
    assert np.max(rot.angle_between(a["q_world_from_sensor"], q_true)) < 1e-6
    assert np.max(np.abs(a["acc"] - acc_true)) < 1e-5
    # time from the ms attribute: within 0.5 ms of the truth
    assert np.max(np.abs(a["t_ns"] - (t_ns - t_ns[0]))) <= 500_000
    # at rest (I-pose) the specific force is +g up and the body-frame rate ~0
    assert np.allclose(np.linalg.norm(a["acc"][30:90], axis=-1), 9.81, atol=0.05)
    assert np.max(np.abs(a["gyr"][30:90])) < 0.05


def test_anatomy_accepts_the_import_in_place_of_a_fusion_result(files, tmp_path):
    written = import_mvnx(read_mvnx(files["4"]), tmp_path)
    with np.load(written["orientations"]) as d:
        est = {k: d[k] for k in d.files}
    assert tuple(str(s) for s in est["sensors"]) == SENSOR_NAMES
    res = run_anatomy(est["t_ns"], list(SENSOR_NAMES), est["q_world_from_sensor"], acc=est["acc"])
    assert res.block.n_frames > 400 and not res.block.stale[10:].any()
    with np.load(written["reference"]) as ref:
        assert ref["q_world_from_segment"].shape[1:] == (23, 4) and ref["joint_angle_deg"].shape[1:] == (22, 3)


def test_our_joint_angles_match_the_files_on_synthetic_truth(files):
    res = compare(files["4"])
    joints = [k for k in res if not k.startswith("_")]
    assert len(joints) == 10
    for j in joints:
        # noiseless: what is left is the nominal I-pose vs the simulator's (a constant ≤ 2°) and
        # 60-Hz resampling of a ±0.5-ms jittered time base
        assert np.all(res[j]["rms_deg"] < 2.0), (j, res[j])
        assert np.all(res[j]["rms_offset_free_deg"] < 0.5), (j, res[j])


def test_a_file_without_sensor_data_or_of_another_version_says_what_to_do(tmp_path):
    p = tmp_path / "bad.mvnx"
    frame = '<frame time="0" type="normal"><orientation>1 0 0 0</orientation></frame>'
    p.write_text(
        '<mvnx version="4"><subject><sensors><sensor label="Pelvis"/></sensors>'
        f"<frames>{frame}</frames></subject></mvnx>"
    )
    with pytest.raises(MvnxError, match="export it with sensor data"):
        read_mvnx(p)
    p.write_text('<mvnx version="2"></mvnx>')
    with pytest.raises(MvnxError, match="versions 3 and 4"):
        read_mvnx(p)
    p.write_text("<mvnx version=")
    with pytest.raises(MvnxError, match="not well-formed"):
        read_mvnx(p)
