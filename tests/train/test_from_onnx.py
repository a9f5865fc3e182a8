"""The torch weights recovered from an exported ONNX BiRAE are the weights that were exported."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnx")

from imocap.train.birae import BiRAE  # noqa: E402
from imocap.train.export import agreement, export_onnx, sidecar  # noqa: E402
from imocap.train.from_onnx import ModelFolderError, load_model_folder, state_dict_from_onnx, torch_gates  # noqa: E402

MODELS = Path(__file__).resolve().parents[2] / "models"
#: torch eval vs onnxruntime float32 rounding over 2 Bi-LSTM layers (the shipped models' export check: 3.6e-6).
TOLERANCE = 1e-5


def _tiny(tmp_path, hidden=16, seed=3):
    torch.manual_seed(seed)
    model = BiRAE(hidden=hidden, layers=2, p=0.2).eval()
    return model, export_onnx(model, tmp_path / "model.onnx")


def test_onnx_initializers_give_back_every_torch_tensor_exactly(tmp_path):
    model, path = _tiny(tmp_path)
    sd, sizes = state_dict_from_onnx(path)
    assert sizes == {"hidden": 16, "layers": 2, "n_in": 30, "n_out": 45}
    want = model.state_dict()
    assert set(sd) == set(want)
    for k, v in want.items():
        assert torch.equal(sd[k], v), k  # a copy of the bits: gate order and bias layout undone exactly


def test_recovered_shipped_models_agree_with_their_onnx_files():
    for name in ("birae-6param", "birae-3param-rate"):
        model, card = load_model_folder(MODELS / name)
        assert model.hidden == card["hidden"] and model.p == card["dropout_p"]
        assert agreement(model, MODELS / name / "model.onnx") < TOLERANCE, name


def test_a_wrong_gate_order_is_caught_by_the_agreement(tmp_path):
    model, path = _tiny(tmp_path)
    sd, sizes = state_dict_from_onnx(path)
    wrong = {k: torch_gates(v.numpy(), sizes["hidden"]) if k.startswith("lstm.") else v for k, v in sd.items()}
    bad = BiRAE(**sizes, p=0.2)
    bad.load_state_dict({k: torch.as_tensor(v) for k, v in wrong.items()})
    assert agreement(bad, path) > 100 * TOLERANCE


def test_a_missing_or_invalid_model_folder_says_what_is_wrong(tmp_path):
    with pytest.raises(ModelFolderError, match="does not exist"):
        load_model_folder(tmp_path / "nope")
    with pytest.raises(ModelFolderError, match="no model.json"):
        load_model_folder(tmp_path)
    (tmp_path / "model.json").write_text("{not json")
    with pytest.raises(ModelFolderError, match="not a valid model card"):
        load_model_folder(tmp_path)
    model, path = _tiny(tmp_path)
    sidecar(model, path, model_id="tiny", kind="6param", rate_hz=60.0, trained=False)
    path.write_bytes(b"garbage")
    with pytest.raises(ModelFolderError, match="not a readable ONNX file"):
        load_model_folder(tmp_path)
    path.unlink()
    with pytest.raises(ModelFolderError, match="no model.onnx"):
        load_model_folder(tmp_path)
    card = json.loads((tmp_path / "model.json").read_text())
    assert card["model_id"] == "tiny"
