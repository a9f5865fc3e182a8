from __future__ import annotations

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnx")
ort = pytest.importorskip("onnxruntime")

from imocap.train.birae import BiRAE  # noqa: E402
from imocap.train.export import agreement, export_onnx, ort_session, run_ort, sidecar  # noqa: E402


def test_export_agrees_with_torch(tmp_path):
    torch.manual_seed(0)
    m = BiRAE(hidden=24, p=0.2)
    path = export_onnx(m, tmp_path / "m.onnx")
    assert agreement(m, path, shapes=((1, 5), (4, 33))) < 1e-5
    sess = ort_session(path)
    assert [i.name for i in sess.get_inputs()] == ["x", "mask"]
    assert [o.name for o in sess.get_outputs()] == ["mu", "logsig"]
    mu, ls = run_ort(sess, np.zeros((2, 7, 30), np.float32), np.ones((2, 7, 24), np.float32))
    assert mu.shape == ls.shape == (2, 7, 45)
    meta = sidecar(m, path, model_id="t", kind="6param", rate_hz=60.0, trained=False)
    on_disk = json.loads((tmp_path / "m.json").read_text())
    assert on_disk["mask_input"] == {"name": "mask", "shape": ["B", "T", 24], "scale": 1.25}
    assert meta["hidden"] == 24 and on_disk["trained"] is False and len(on_disk["output_joints"]) == 15
