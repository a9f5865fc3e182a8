"""σ calibration: per-joint factors restore 68 % coverage on the data they were fitted on; serving applies them."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from imocap.core.pose.uncertainty import combine
from imocap.runtime.pose_model import DEFAULT_MODEL_DIR, ModelError, PoseModel, engine
from imocap.train.sigma_calibration import TARGET, calibrate, fit_scale


def test_the_factor_of_a_gaussian_whose_sigma_is_half_the_truth_is_two():
    rng = np.random.default_rng(0)
    T = 40_000
    sigma = np.full((T, 45), 0.1)
    true = sigma.copy()
    true[:, :3] *= 2.0  # the first joint's σ is half its errors' spread
    y = rng.normal(0.0, true)
    s = fit_scale(np.zeros_like(y), sigma, y)
    assert s.shape == (45,)
    np.testing.assert_allclose(s[:3], 2.0, rtol=0.03)
    np.testing.assert_allclose(s[3:], 1.0, rtol=0.03)
    assert abs(np.mean(np.abs(y) <= sigma * s) - TARGET) < 0.01


def test_combine_scales_both_parts():
    mu, ls = np.zeros((4, 3, 45)), np.log(np.full((4, 3, 45), 0.1))
    mu[1] = 0.05
    a, b = combine(mu, ls), combine(mu, ls, scale=np.full(45, 2.0))
    np.testing.assert_allclose(b.sigma_aleatoric, 2 * a.sigma_aleatoric)
    np.testing.assert_allclose(b.sigma_epistemic, 2 * a.sigma_epistemic)
    np.testing.assert_array_equal(a.mu, b.mu)


@pytest.mark.skipif(not (DEFAULT_MODEL_DIR / "stream.onnx").is_file(), reason="no shipped model")
def test_calibrate_writes_the_card_and_every_engine_applies_it(tmp_path, fake_build):
    for f in ("model.json", "model.onnx", "stream.onnx"):
        shutil.copy(DEFAULT_MODEL_DIR / f, tmp_path / f)
    entry = calibrate(tmp_path, fake_build / "val.npz", samples=2)
    assert abs(entry["within_1sigma_after"] - TARGET) < 0.03
    m = PoseModel.load(tmp_path)
    np.testing.assert_allclose(m.scale(), entry["scale"])
    assert m.scale(calibrated=False) is None
    x = np.random.default_rng(1).normal(size=(1, 40, 30)).astype(np.float32)
    window = engine(m, 1, "window")(x, slice(None))
    raw = engine(m, 1, "window", calibrated=False)(x, slice(None))
    np.testing.assert_allclose(window.sigma_aleatoric, raw.sigma_aleatoric * np.asarray(entry["scale"]), rtol=1e-6)
    card = json.loads((tmp_path / "model.json").read_text())
    card["sigma_calibration"]["scale"] = [1.0] * 44
    (tmp_path / "model.json").write_text(json.dumps(card))
    with pytest.raises(ModelError, match="45 positive numbers"):
        PoseModel.load(tmp_path)
