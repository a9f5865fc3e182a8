"""ONNX export of a BiRAE: inputs ``x`` [B, T, 30] and ``mask`` [B, T, H], outputs ``mu``, ``logsig``.

TorchScript exporter (``dynamo=False``, opset 17), dynamic B and T, as measured in
``docs/pose-runtime-notes.md`` (§1 export, §3 int8). The MC-dropout mask is an explicit input (float32,
already scaled by 1/(1-p); all ones = the deterministic eval model). A JSON sidecar ``<model>.json`` beside the
``.onnx`` says what the model expects (see :func:`sidecar`).
"""

from __future__ import annotations

import hashlib
import json
import warnings
from pathlib import Path

import numpy as np
import torch

from imocap.train.birae import BiRAE

OPSET = 17
INPUT_NAMES = ("x", "mask")
OUTPUT_NAMES = ("mu", "logsig")


class _WithMask(torch.nn.Module):
    def __init__(self, model: BiRAE):
        super().__init__()
        self.model = model

    def forward(self, x, mask):
        return self.model(x, mask)


def export_onnx(model: BiRAE, path: str | Path) -> Path:
    """Write ``path`` (fp32 ONNX) from ``model`` in eval mode; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    model = model.eval()
    x = torch.zeros(2, 50, model.n_in)
    mask = torch.ones(2, 50, model.hidden)
    axes = {"x": {0: "B", 1: "T"}, "mask": {0: "B", 1: "T"}, "mu": {0: "B", 1: "T"}, "logsig": {0: "B", 1: "T"}}
    return write_onnx(_WithMask(model), (x, mask), path, INPUT_NAMES, OUTPUT_NAMES, axes)


def write_onnx(net: torch.nn.Module, args: tuple, path: Path, inputs, outputs, axes: dict) -> Path:
    """torch.onnx.export of ``net`` on example ``args`` to ``path`` (TorchScript exporter, OPSET, dynamic ``axes``)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # deprecation + tracer + LSTM batch-size warnings (all harmless, see notes)
        torch.onnx.export(
            net,
            args,
            str(path),
            dynamo=False,
            opset_version=OPSET,
            input_names=list(inputs),
            output_names=list(outputs),
            dynamic_axes=axes,
        )
    return path


def ort_session(path: str | Path, threads: int = 1):
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    return ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])


def run_ort(sess, x: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mu, logsig = sess.run(list(OUTPUT_NAMES), {"x": x.astype(np.float32), "mask": mask.astype(np.float32)})
    return mu, logsig


def agreement(model: BiRAE, path: str | Path, shapes=((1, 7), (3, 120)), seed: int = 0) -> float:
    """Max abs difference torch vs onnxruntime over mu and logsig, random inputs and MC masks."""
    sess = ort_session(path)
    g = torch.Generator().manual_seed(seed)
    worst = 0.0
    model = model.eval()
    for b, t in shapes:
        x = torch.randn(b, t, model.n_in, generator=g)
        for mask in (torch.ones(b, t, model.hidden), model.dropout_mask((b, t), generator=g)):
            with torch.no_grad():
                mu_t, ls_t = model(x, mask)
            mu_o, ls_o = run_ort(sess, x.numpy(), mask.numpy())
            worst = max(worst, float(np.abs(mu_o - mu_t.numpy()).max()), float(np.abs(ls_o - ls_t.numpy()).max()))
    return worst


def quantize_int8(src: str | Path, dst: str | Path) -> Path:
    """onnxruntime dynamic int8 quantization (QInt8 weights, per channel)."""
    import logging

    from onnxruntime.quantization import QuantType, quantize_dynamic

    logging.getLogger().setLevel(logging.ERROR)
    quantize_dynamic(str(src), str(dst), weight_type=QuantType.QInt8, per_channel=True)
    return Path(dst)


def sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def sidecar(
    model: BiRAE,
    onnx_path: str | Path,
    *,
    model_id: str,
    kind: str,
    rate_hz: float,
    trained: bool,
    extra: dict | None = None,
) -> dict:
    """Write ``<model>.json`` beside ``onnx_path``: what serving needs to feed the model, and its provenance."""
    from imocap.core.body.joints import JOINT_NAMES
    from imocap.core.pose.features import INPUT_SENSORS, MAJOR_JOINTS, ROOT_SENSOR

    onnx_path = Path(onnx_path)
    meta = {
        "model_id": model_id,
        "trained": trained,
        "file": onnx_path.name,
        "sha256": sha256(onnx_path),
        "bytes": onnx_path.stat().st_size,
        "architecture": "BiRAE (thesis 7.5.1): Linear(30->H)+ReLU, x mask, Bi-LSTM(H) x layers, heads mu, logsig",
        "input_kind": kind,
        "input_sensors": list(INPUT_SENSORS),
        "root_sensor": ROOT_SENSOR,
        "output_joints": [JOINT_NAMES[j] for j in MAJOR_JOINTS],
        "output_joint_indices": list(MAJOR_JOINTS),
        "hidden": model.hidden,
        "layers": model.layers,
        "dropout_p": model.p,
        "rate_hz": rate_hz,
        "inputs": {
            "x": {"shape": ["B", "T", model.n_in], "dtype": "float32", "meaning": "features.model_inputs"},
            "mask": {
                "shape": ["B", "T", model.hidden],
                "dtype": "float32",
                "meaning": "MC-dropout mask: (U[0,1) >= p) / (1 - p) per element; all ones = deterministic",
            },
        },
        "mask_input": {"name": "mask", "shape": ["B", "T", model.hidden], "scale": 1.0 / (1.0 - model.p)},
        "outputs": {
            "mu": {
                "shape": ["B", "T", model.n_out],
                "meaning": "exp-maps (rad) of output_joints, features.joint_rotvec",
            },
            "logsig": {"shape": ["B", "T", model.n_out], "meaning": "log σ (rad) per exp-map component (aleatoric)"},
        },
        "opset": OPSET,
    }
    meta.update(extra or {})
    onnx_path.with_suffix(".json").write_text(json.dumps(meta, indent=2, default=_jsonable) + "\n")
    return meta


def _jsonable(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
