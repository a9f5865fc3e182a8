"""``imocap train pose --finetune``: the clip split, a tiny fine-tune to a loadable model folder, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnx")

from imocap.cli.main import main  # noqa: E402
from imocap.train.birae import BiRAE  # noqa: E402
from imocap.train.export import export_onnx, sidecar  # noqa: E402
from imocap.train.finetune import FinetuneError, activity_of, split_clips  # noqa: E402

#: a few steps on tiny windows: the pipeline end to end in seconds, nothing learnt.
TINY_CONFIG = """{
  seed: 0, threads: 1, variants: 1, window: 60, min_len: 20, batch: 2,
  lr_decay: { rate: 0.9, every: 10 }, val: { every: 2, patience: 2, window: 60, select: "mpjae" },
  checkpoint_every: 2, log_every: 1,
  phases: [{ name: "finetune", inputs: "aug", steps: 3, lr: 1e-3 }],
}"""


def test_activity_groups_drop_take_numbers():
    assert activity_of("HDM_dg_squat1Reps_037_120.amc.xz") == "HDM_dg_squat1Reps"
    assert activity_of("13/13_29.amc") == "13/13"
    assert activity_of("walk.bvh") == "walk"


def test_split_holds_out_every_third_clip_of_each_activity_and_is_deterministic():
    rels = [f"HDM_dg_squat1Reps_{i:03d}_120.amc" for i in range(6)] + [
        "HDM_dg_kick_001_120.amc",
        "HDM_dg_kick_002_120.amc",
        "HDM_dg_lie_001_120.amc",
    ]
    s = split_clips(list(reversed(rels)))
    assert s.heldout == sorted(
        ["HDM_dg_squat1Reps_002_120.amc", "HDM_dg_squat1Reps_005_120.amc", "HDM_dg_kick_002_120.amc"]
    )
    assert "HDM_dg_lie_001_120.amc" not in s.heldout  # a single clip of an activity is kept for fine-tuning
    assert sorted(s.finetune + s.val + s.heldout) == sorted(rels) and not set(s.val) & set(s.finetune)
    assert len(s.val) == 1 and s == split_clips(rels)
    with pytest.raises(FinetuneError, match="at least 3 clips"):
        split_clips(["a_1.bvh", "b_1.bvh"])


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """An exercise folder of 4 procedural walking clips (1.5 s, BVH)."""
    from imocap.core.mocap.bvh import motion_to_bvh, write_bvh
    from imocap.core.motion import generate

    data = tmp_path_factory.mktemp("ft") / "exercises"
    data.mkdir()
    for i in range(4):
        write_bvh(data / f"walk_{i + 1}.bvh", motion_to_bvh(generate("walk", 1.5, rate_hz=60.0, seed=i)))
    return data


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A model folder of an untrained H=16 BiRAE (model.onnx + model.json)."""
    torch.manual_seed(0)
    model = BiRAE(hidden=16, layers=2, p=0.2).eval()
    folder = tmp_path_factory.mktemp("ft") / "base"
    sidecar(model, export_onnx(model, folder / "model.onnx"), model_id="tiny-base", kind="6param", rate_hz=60.0,
            trained=False)  # fmt: skip
    return folder


def test_tiny_finetune_writes_a_loadable_model_folder_that_says_what_it_was_tuned_from(data, base, tmp_path, capsys):
    from conftest import fake_split

    from imocap.runtime.pose_model import PoseModel

    (tmp_path / "tiny.json5").write_text(TINY_CONFIG)
    replay = fake_split(tmp_path / "base_train.npz", lens=(100, 200), seed=2)  # the base's "training data"
    out, model_out = tmp_path / "run", tmp_path / "tuned"
    argv = ["train", "pose", "--finetune", str(base), "--data", str(data), "--config", str(tmp_path / "tiny.json5"),
            "--out", str(out), "--model-out", str(model_out), "--no-progress", "--replay", str(replay),
            "--replay-minutes", "0.02"]  # fmt: skip
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "| before: `tiny-base` |" in printed and "| after: `tiny-base-ft-exercises` |" in printed
    model = PoseModel.load(model_out)
    assert model.model_id == "tiny-base-ft-exercises" and model.hidden == 16
    card = json.loads((model_out / "model.json").read_text())
    ft = card["fine_tuned"]
    assert ft["from"] == f"fine-tuned from tiny-base on {data}"
    assert ft["split"]["heldout"] == ["walk_3.bvh"] and ft["split"]["val"] == ["walk_4.bvh"]
    assert ft["phases"][0]["steps_run"] == 3 and ft["data"]["replay"]["sequences"] >= 1  # 0.02 min = 72 frames
    assert f"fine-tuned from tiny-base on {data}" in (model_out / "MODEL_CARD.md").read_text()
    report = json.loads((model_out / "finetune_report.json").read_text())
    assert report["heldout_clips"] == ["walk_3.bvh"] and report["before"]["frames"] == report["after"]["frames"] == 90
    x = np.zeros((1, 20, 30), np.float32)
    assert not np.allclose(PoseModel.load(base).run(x)[0], model.run(x)[0])  # the weights did change
    assert main([*argv, "--resume"]) == 0  # resuming a finished run re-exports the same model
    again = tmp_path / "again.json"
    assert main(["bench", "pose-finetune", "--model", str(model_out), "--json", str(again)]) == 0
    assert json.loads(again.read_text())["after"] == report["after"]  # the bench repeats the report
    assert main(["bench", "pose-finetune", "--model", str(base)]) == 2
    assert "not a fine-tuned model" in capsys.readouterr().err


def test_finetune_explains_bad_input(data, base, tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    cases = [
        (["--finetune", str(tmp_path / "nope"), "--data", str(data)], "does not exist"),
        (["--finetune", str(empty), "--data", str(data)], "no model.json"),
        (["--finetune", str(base)], "needs --data DIR"),
        (["--finetune", str(base), "--data", str(tmp_path / "nodata")], "is not a folder"),
        (["--finetune", str(base), "--data", str(empty)], "no .amc/.bvh"),
        (["--finetune", str(base), "--data", str(data), "--include", "*run*"], "no mocap file matches"),
        (["--finetune", str(base), "--data", str(data), "--include", "walk_[12]*"], "at least 3 clips"),
        (["--finetune", str(base), "--data", str(data), "--steps", "0"], "--steps must be"),
        (
            ["--finetune", str(base), "--data", str(data), "--replay", str(tmp_path / "no.npz")],
            "give a built train.npz",
        ),
        ([], "--config FILE"),
    ]
    for args, msg in cases:
        assert main(["train", "pose", "--out", str(tmp_path / "run"), *args]) == 2, args
        assert msg in capsys.readouterr().err, args


def test_replay_appends_whole_base_sequences_in_a_seeded_order_and_never_a_held_out_clip(tmp_path):
    from conftest import fake_split

    from imocap.train.replay import append_replay

    ft = fake_split(tmp_path / "train.npz", lens=(50, 60), seed=0)
    base = fake_split(tmp_path / "base.npz", lens=(100, 200, 300, 400), seed=1)  # sequences s0..s3
    added = append_replay(ft, base, minutes=450 / 3600, seed=0, exclude=["s2"])
    with np.load(ft) as a, np.load(base) as b:
        names = [str(s) for s in a["seq_name"]]
        assert names[:2] == ["s0", "s1"] and "s2" not in names[2:] and added["sequences"] == len(names) - 2
        assert sum(a["seq_len"][2:]) >= 450 and a["seq_len"].sum() == len(a["joint_rotvec"])
        for k, name in enumerate(names[2:], start=2):  # each appended sequence is a copy of the base's
            i = [str(s) for s in b["seq_name"]].index(name)
            s, n = a["seq_start"][k], a["seq_len"][k]
            np.testing.assert_array_equal(a["joint_rotvec"][s : s + n], b["joint_rotvec"][b["seq_start"][i] :][:n])
    again = fake_split(tmp_path / "again.npz", lens=(50, 60), seed=0)
    assert append_replay(again, base, minutes=450 / 3600, seed=0, exclude=["s2"]) == added | {"file": str(base)}
