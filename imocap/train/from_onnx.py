"""A BiRAE's torch weights recovered from its exported ONNX file (the inverse of :func:`export.export_onnx`).

Shipped model folders hold ``model.onnx`` and ``model.json`` but no torch checkpoint, so fine-tuning
(:mod:`imocap.train.finetune`) starts from the ONNX initializers. The graph is read by structure, not
by initializer names (the exporter names most of them ``onnx::MatMul_321`` and the like):

- input layer: the ``MatMul`` that consumes graph input ``x`` (weight [n_in, H], torch's transposed)
  and the ``Add`` after it (bias [H]);
- heads: the ``Add`` that produces graph output ``mu`` / ``logsig`` and the ``MatMul`` feeding it
  (weight [2H, n_out], bias [n_out]);
- Bi-LSTM layer k: the k-th ``LSTM`` node in graph order (ONNX graphs are topologically sorted), with
  ``W`` [2, 4H, in], ``R`` [2, 4H, H], ``B`` [2, 8H]; direction 0 is forward, 1 is torch's ``_reverse``.

ONNX stacks the LSTM gates as (i, o, f, c), torch as (i, f, g, o) (g is ONNX's c, the cell candidate),
so torch = ONNX blocks [0, 2, 3, 1]; ``B`` is [Wb, Rb] (input then recurrent bias, each 4H), torch's
``bias_ih`` and ``bias_hh``. ``tests/train/test_from_onnx.py`` proves the round trip with
:func:`imocap.train.export.agreement` (max |Δ| ~1e-6).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from imocap.train.birae import BiRAE

#: torch gate block k is ONNX gate block ONNX_FROM_TORCH_GATE[k]: torch (i, f, g, o) from ONNX (i, o, f, c).
ONNX_FROM_TORCH_GATE = (0, 2, 3, 1)


class ModelFolderError(ValueError):
    """A model folder cannot be turned back into a torch BiRAE; the message says what is wrong."""


def torch_gates(a: np.ndarray, hidden: int) -> np.ndarray:
    """ONNX gate order (i, o, f, c) → torch (i, f, g, o) along axis 0; a: [4H, ...]."""
    blocks = [a[k * hidden : (k + 1) * hidden] for k in range(4)]
    return np.concatenate([blocks[k] for k in ONNX_FROM_TORCH_GATE], axis=0)


def _graph_parts(model) -> tuple[dict, dict, dict]:
    g = model.graph
    inits = {i.name: i for i in g.initializer}
    producer = {o: n for n in g.node for o in n.output}
    consumers: dict[str, list] = {}
    for n in g.node:
        for i in n.input:
            consumers.setdefault(i, []).append(n)
    return inits, producer, consumers


def _array(inits: dict, name: str, where: str) -> np.ndarray:
    from onnx import numpy_helper

    if name not in inits:
        raise ModelFolderError(f"{where}: '{name}' is not an initializer (a quantized or re-written graph?)")
    return numpy_helper.to_array(inits[name]).astype(np.float32)


def _linear(inits, matmul, add, where: str) -> tuple[np.ndarray, np.ndarray]:
    """(weight [out, in] as torch stores it, bias [out]) of a MatMul + Add pair."""
    if matmul is None or matmul.op_type != "MatMul" or add is None or add.op_type != "Add":
        raise ModelFolderError(f"{where}: expected MatMul → Add (an fp32 export of imocap.train.export)")
    w_name = next((i for i in matmul.input if i in inits), None)
    b_name = next((i for i in add.input if i in inits), None)
    if w_name is None or b_name is None:
        raise ModelFolderError(f"{where}: the MatMul/Add pair has no weight or bias initializer")
    return _array(inits, w_name, where).T.copy(), _array(inits, b_name, where)


def state_dict_from_onnx(path: str | Path) -> tuple[dict[str, torch.Tensor], dict]:
    """(BiRAE state_dict, sizes {hidden, layers, n_in, n_out}) from an exported ONNX BiRAE at ``path``."""
    import onnx

    path = Path(path)
    where = str(path)
    try:
        model = onnx.load(str(path))
    except Exception as e:  # noqa: BLE001 - onnx raises DecodeError, OSError, ...
        raise ModelFolderError(f"{where} is not a readable ONNX file ({type(e).__name__}: {e})") from None
    inits, producer, consumers = _graph_parts(model)
    first = next((n for n in consumers.get("x", []) if n.op_type == "MatMul"), None)
    add = next((n for n in consumers.get(first.output[0], []) if n.op_type == "Add"), None) if first else None
    w_in, b_in = _linear(inits, first, add, f"{where} (input layer)")
    sd = {"inp.weight": w_in, "inp.bias": b_in}
    for head in ("mu", "logsig"):
        add = producer.get(head)
        mm = next((producer.get(i) for i in add.input if i in producer), None) if add is not None else None
        sd[f"{head}.weight"], sd[f"{head}.bias"] = _linear(inits, mm, add, f"{where} (head {head})")
    lstms = [n for n in model.graph.node if n.op_type == "LSTM"]
    if not lstms:
        raise ModelFolderError(f"{where}: no LSTM node (not a BiRAE export)")
    hidden = b_in.shape[0]
    for k, node in enumerate(lstms):
        attrs = {a.name: a for a in node.attribute}
        direction = attrs["direction"].s.decode() if "direction" in attrs else "forward"
        if direction != "bidirectional" or attrs["hidden_size"].i != hidden:
            raise ModelFolderError(
                f"{where}: LSTM {k} is {direction} with hidden {attrs['hidden_size'].i}, "
                f"expected bidirectional {hidden}"
            )
        w, r, b = (_array(inits, node.input[i], f"{where} (LSTM {k})") for i in (1, 2, 3))
        for d, suffix in enumerate(("", "_reverse")):
            sd[f"lstm.weight_ih_l{k}{suffix}"] = torch_gates(w[d], hidden)
            sd[f"lstm.weight_hh_l{k}{suffix}"] = torch_gates(r[d], hidden)
            sd[f"lstm.bias_ih_l{k}{suffix}"] = torch_gates(b[d, : 4 * hidden], hidden)
            sd[f"lstm.bias_hh_l{k}{suffix}"] = torch_gates(b[d, 4 * hidden :], hidden)
    sizes = {"hidden": hidden, "layers": len(lstms), "n_in": w_in.shape[1], "n_out": sd["mu.weight"].shape[0]}
    return {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in sd.items()}, sizes


def read_card(folder: str | Path) -> dict:
    """model.json of a model folder, checked as serving checks it (ModelFolderError if absent or invalid)."""
    from imocap.runtime.pose_model import ModelCard, ModelError

    folder = Path(folder)
    if not folder.is_dir():
        raise ModelFolderError(f"model folder {folder} does not exist (give a folder with model.onnx and model.json)")
    card_path = folder / "model.json"
    if not card_path.is_file():
        raise ModelFolderError(
            f"{folder}: no model.json (the model card); is this a model folder like models/birae-6param?"
        )
    try:
        card = json.loads(card_path.read_text())
        ModelCard.from_dict(card, str(card_path))
    except (json.JSONDecodeError, UnicodeDecodeError, ModelError) as e:
        raise ModelFolderError(f"{card_path} is not a valid model card ({e})") from None
    return card


def load_model_folder(folder: str | Path) -> tuple[BiRAE, dict]:
    """(BiRAE in eval mode with the ONNX file's weights, the model card) of a model folder."""
    folder = Path(folder)
    card = read_card(folder)
    onnx_path = folder / card.get("file", "model.onnx")
    if not onnx_path.is_file():
        raise ModelFolderError(f"{folder}: no {onnx_path.name} (model.json names '{card.get('file')}')")
    sd, sizes = state_dict_from_onnx(onnx_path)
    if sizes["hidden"] != card["hidden"]:
        raise ModelFolderError(f"{onnx_path}: hidden {sizes['hidden']} but model.json says {card['hidden']}")
    model = BiRAE(**sizes, p=float(card["dropout_p"]))
    model.load_state_dict(sd)
    return model.eval(), card
