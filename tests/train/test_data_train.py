from __future__ import annotations

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from imocap.train.data import WindowSampler, fixed_windows, load_split  # noqa: E402
from imocap.train.train import DEFAULTS, _merge, train  # noqa: E402


def test_windows(fake_build):
    d = load_split(fake_build / "train.npz", "6param", "clean")
    assert [a.shape for a in d.x] == [(90, 30), (40, 30), (350, 30)] and d.y[0].shape == (90, 45)
    s = WindowSampler(d, window=100, min_len=60)
    assert s.index == [0, 2]  # 40 frames < min_len: skipped
    x, y, w = s.batch(8, (0, 0, 5))
    assert x.shape == (8, 100, 30) and y.shape == (8, 100, 45) and w.shape == (8, 100)
    assert set(w.sum(1).tolist()) <= {90.0, 100.0}  # the 90-frame sequence is padded
    x2, _, _ = s.batch(8, (0, 0, 5))
    assert np.array_equal(x, x2)
    xv, yv, wv = fixed_windows(d, 100)
    assert len(xv) == 1 + 1 + 4 and wv.sum() == 480
    rate = load_split(fake_build / "train.npz", "3param_rate", "aug")
    assert rate.x[0].shape == (90, 30)


def _cfg(data):
    return _merge(
        DEFAULTS,
        {
            "data": str(data),
            "threads": 1,
            "model": {"hidden": 8},
            "window": 50,
            "min_len": 30,
            "batch": 2,
            "lr_decay": {"every": 10},
            "val": {"every": 4, "patience": 10, "window": 50},
            "checkpoint_every": 3,
            "log_every": 2,
            "phases": [
                {"name": "pretrain", "inputs": "clean", "steps": 6, "lr": 1e-3},
                {"name": "finetune", "inputs": "aug", "steps": 4, "lr": 5e-4},
            ],
        },
    )


def test_train_resume_is_deterministic(fake_build, tmp_path):
    cfg = _cfg(fake_build)
    full = train(cfg, tmp_path / "a", progress=False)
    assert train(cfg, tmp_path / "b", progress=False, stop_after=5) is None
    with pytest.raises(FileExistsError):
        train(cfg, tmp_path / "b", progress=False)
    resumed = train(cfg, tmp_path / "b", resume=True, progress=False, stop_after=3)
    assert resumed is None
    resumed = train(cfg, tmp_path / "b", resume=True, progress=False)
    a = torch.load(tmp_path / "a" / "model.pt", weights_only=False)["model"]
    b = torch.load(tmp_path / "b" / "model.pt", weights_only=False)["model"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert full["val"]["aug"]["mpjae_deg"] == resumed["val"]["aug"]["mpjae_deg"]
    assert [p["steps_run"] for p in full["phases"]] == [6, 4]
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert set(summary["val"]["clean"]["mpjae_deg"]) == {"distal", "tracking", "other", "all15"}


def test_aux_reconstruction_for_3param_rate(fake_build, tmp_path):
    cfg = _merge(_cfg(fake_build), {"kind": "3param_rate", "aux_weight": 1.0})
    cfg["phases"] = [{"name": "pretrain", "inputs": "clean", "steps": 2, "lr": 1e-3}]
    train(cfg, tmp_path / "r", progress=False)
    ck = torch.load(tmp_path / "r" / "model.pt", weights_only=False)
    assert ck["model"]["rec.weight"].shape == (15, 16)
    with pytest.raises(ValueError, match="3param_rate"):
        train(_merge(_cfg(fake_build), {"aux_weight": 1.0}), tmp_path / "s", progress=False)


def test_ship_exports_sidecar_and_card(fake_build, tmp_path):
    pytest.importorskip("onnxruntime")
    from imocap.train.ship import model_card, ship

    cfg = _cfg(fake_build)
    cfg["phases"] = [{"name": "pretrain", "inputs": "clean", "steps": 2, "lr": 1e-3}]
    train(cfg, tmp_path / "run", progress=False, command="imocap train pose --config X")
    meta = ship(tmp_path / "run", tmp_path / "m", int8=True, golden=tmp_path / "g.npz")
    assert (tmp_path / "g.npz").exists()
    assert meta["trained"] is True and meta["export_check"]["max_abs_diff"] < 1e-5
    assert meta["training"]["command"] == "imocap train pose --config X"
    assert "mc8" in meta["val_metrics"]["onnx"]["fp32"]
    assert "int8" in meta and (tmp_path / "m" / "model.int8.onnx").exists() == meta["int8"]["shipped"]
    card = model_card(tmp_path / "m").read_text()
    assert "CC BY-SA 3.0" in card and "| val" in card


def test_dip_baseline_trains_with_acceleration_reconstruction(fake_build, tmp_path):
    """Kind 'dip': 60 inputs (accelerations synthesised from the targets' motion), DIP's auxiliary
    head reconstructs the 15 acceleration columns; the augmented inputs differ from the clean ones."""
    clean = load_split(fake_build / "val.npz", "dip", "clean")
    aug = load_split(fake_build / "val.npz", "dip", "aug")
    assert clean.x[0].shape == (70, 60)
    assert np.array_equal(clean.x[0][:, :45], aug.x[0][:, :45])  # the fake split's aug orientations are clean
    assert not np.allclose(clean.x[0][:, 45:], aug.x[0][:, 45:])  # acceleration noise
    short = load_split(fake_build / "val.npz", "dip", "clean", acc_height_m=1.55)  # another body's sites
    assert np.array_equal(short.x[0][:, :45], clean.x[0][:, :45])
    assert not np.allclose(short.x[0][:, 45:], clean.x[0][:, 45:])
    cfg = _merge(_cfg(fake_build), {"kind": "dip", "aux_weight": 1.0})
    cfg["phases"] = [{"name": "pretrain", "inputs": "aug", "steps": 2, "lr": 1e-3}]
    train(cfg, tmp_path / "d", progress=False)
    ck = torch.load(tmp_path / "d" / "model.pt", weights_only=False)
    assert ck["model"]["inp.weight"].shape == (8, 60)  # H = 8
    assert ck["model"]["rec.weight"].shape == (15, 16)
