"""The shipped pose model reproduces its golden outputs in onnxruntime (no torch needed)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

ort = pytest.importorskip("onnxruntime")

ROOT = Path(__file__).resolve().parents[2]
MODEL = ROOT / "models" / "birae-6param" / "model.onnx"
GOLDEN = ROOT / "tests" / "golden" / "pose_model_io.npz"


def test_shipped_model_matches_golden():
    meta = json.loads(MODEL.with_suffix(".json").read_text())
    g = np.load(GOLDEN)
    assert g["mask"].shape[-1] == meta["hidden"] == meta["mask_input"]["shape"][-1]
    sess = ort.InferenceSession(str(MODEL), providers=["CPUExecutionProvider"])
    mu, logsig = sess.run(["mu", "logsig"], {"x": g["x"], "mask": g["mask"]})
    np.testing.assert_allclose(mu, g["mu"], atol=1e-5)
    np.testing.assert_allclose(logsig, g["logsig"], atol=1e-5)
    assert meta["sha256"] and MODEL.stat().st_size == meta["bytes"] <= 25 * 2**20
