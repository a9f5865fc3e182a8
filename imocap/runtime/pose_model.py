"""The pose model in onnxruntime: load an ONNX BiRAE and its model card, run it, draw MC-dropout masks.

A model is a folder with ``model.onnx`` and ``model.json`` (the card: ``model_id``, ``input_kind``,
``hidden``, ``dropout_p``, ``rate_hz``, ``mask_input.name``; see models/birae-6param/model.json).
The interface is the contract of :mod:`imocap.core.pose.features`:

    inputs   x [B, T, 30] float32 (features.model_inputs), mask [B, T, H] float32
             (dropout mask already scaled by 1/(1-p); all ones = deterministic)
    outputs  mu [B, T, 45] rad (exp-maps of the 15 major joints), logsig [B, T, 45] (log σ, rad)

Dropout is an explicit mask input because onnxruntime's optimizer removes Dropout nodes
(docs/pose-runtime-notes.md §2). Masks are drawn here from a seeded numpy generator, so a run is
reproducible: the same seed and the same sequence of calls give the same outputs.

    model = PoseModel.load("models/birae-6param", threads=1, seed=0)
    mu, logsig = model.run(x)                       # deterministic
    mu, logsig = model.run(x, model.mask(*x.shape[:2]))   # one MC-dropout draw per row
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from imocap.core.body.joints import MAJOR_JOINTS
from imocap.core.pose.features import INPUT_KINDS, INPUT_SENSORS, N_INPUTS, N_OUTPUTS, ROOT_SENSOR

DEFAULT_MODEL_DIR = Path(__file__).resolve().parents[2] / "models" / "birae-6param"


class ModelError(ValueError):
    """A pose model cannot be loaded or run; the message says which file or field is wrong."""


@dataclass(frozen=True)
class ModelCard:
    """What model.json says about a pose model (the fields serving needs)."""

    model_id: str
    input_kind: str  # one of features.INPUT_KINDS
    hidden: int  # H, width of the mask input
    dropout_p: float  # MC-dropout probability (the training dropout)
    rate_hz: float  # frame rate the model was trained at, Hz
    mask_input: str = "mask"
    x_input: str = "x"
    trained: bool = True
    file: str = "model.onnx"
    sha256: str | None = None
    stream_file: str | None = None  # the streaming graph (imocap/train/stream.py), if the folder has one
    stream_sha256: str | None = None
    sigma_scale: tuple[float, ...] | None = None  # [45] σ calibration (imocap/train/sigma_calibration.py)

    @classmethod
    def from_dict(cls, d: dict, where: str) -> ModelCard:
        if not isinstance(d, dict):
            raise ModelError(f"{where}: the model card must be one JSON object")

        def need(*names):
            for n in names:
                if n in d:
                    return d[n]
            raise ModelError(
                f"{where}: the model card has no '{names[0]}' (needs model_id, input_kind, hidden, "
                "dropout_p, rate_hz, mask_input)"
            )

        stream = d.get("stream") if isinstance(d.get("stream"), dict) else {}
        mask = d.get("mask_input", "mask")
        mask_name = mask.get("name", "mask") if isinstance(mask, dict) else str(mask)
        try:
            card = cls(
                model_id=str(need("model_id", "name")),
                input_kind=str(need("input_kind", "kind")),
                hidden=int(need("hidden", "H")),
                dropout_p=float(need("dropout_p", "dropout", "p")),
                rate_hz=float(need("rate_hz")),
                mask_input=mask_name,
                trained=bool(d.get("trained", True)),
                file=str(d.get("file", "model.onnx")),
                sha256=d.get("sha256"),
                stream_file=stream.get("file"),
                stream_sha256=stream.get("sha256"),
                sigma_scale=_sigma_scale(d.get("sigma_calibration"), where),
            )
        except (TypeError, ValueError) as e:
            if isinstance(e, ModelError):
                raise
            raise ModelError(f"{where}: a model card field has the wrong type ({e})") from None
        if card.input_kind not in INPUT_KINDS:
            raise ModelError(f"{where}: input_kind {card.input_kind!r} is not one of {', '.join(INPUT_KINDS)}")
        if card.hidden < 1 or not 0.0 <= card.dropout_p < 1.0 or card.rate_hz <= 0:
            raise ModelError(f"{where}: need hidden ≥ 1, 0 ≤ dropout_p < 1 and rate_hz > 0")
        joints = d.get("output_joint_indices")
        if joints is not None and tuple(joints) != tuple(MAJOR_JOINTS):
            raise ModelError(
                f"{where}: output_joint_indices {joints} differ from features.MAJOR_JOINTS {list(MAJOR_JOINTS)}"
            )
        sensors = d.get("input_sensors")
        if sensors is not None and tuple(sensors) != INPUT_SENSORS:
            raise ModelError(f"{where}: input_sensors {sensors} differ from features.INPUT_SENSORS")
        if d.get("root_sensor", ROOT_SENSOR) != ROOT_SENSOR:
            raise ModelError(f"{where}: root_sensor {d['root_sensor']!r} is not {ROOT_SENSOR!r}")
        return card


def _sigma_scale(cal, where: str) -> tuple[float, ...] | None:
    """The [45] σ factors of a card's ``sigma_calibration`` (None when it has none)."""
    if cal is None:
        return None
    scale = cal.get("scale") if isinstance(cal, dict) else None
    if not isinstance(scale, list) or len(scale) != N_OUTPUTS or not all(float(v) > 0 for v in scale):
        raise ModelError(f"{where}: sigma_calibration.scale must be {N_OUTPUTS} positive numbers")
    return tuple(float(v) for v in scale)


def _resolve(path: str | Path) -> tuple[Path, Path]:
    """(model.json, folder) for a model folder or for the path of its model.json / .onnx file."""
    p = Path(path).expanduser()
    if p.is_dir():
        return p / "model.json", p
    if p.suffix == ".json":
        return p, p.parent
    if p.suffix == ".onnx":
        return p.parent / "model.json", p.parent
    if not p.exists():
        raise ModelError(f"pose model {p} does not exist (give a model folder with model.onnx and model.json)")
    raise ModelError(f"pose model {p}: give a model folder, its model.json or its .onnx file")


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _checked_file(folder: Path, name: str, sha256: str | None) -> Path:
    """``folder``/``name``, which must exist and (when ``sha256`` is given) have that digest."""
    path = folder / name
    if not path.is_file():
        raise ModelError(f"pose model {folder}: no {name} (model.json names it)")
    if sha256 and _sha256(path) != sha256:
        raise ModelError(
            f"{path}: its sha256 differs from model.json's; the file is damaged or belongs to another card"
        )
    return path


def _session(path: Path, threads: int):
    """An onnxruntime CPU session of ``path`` with ``threads`` intra-op threads (inter-op 1)."""
    import onnxruntime as ort

    if not path.is_file():
        raise ModelError(f"{path} does not exist")
    so = ort.SessionOptions()
    so.intra_op_num_threads = int(threads)
    so.inter_op_num_threads = 1
    so.log_severity_level = 3
    try:
        return ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
    except Exception as e:  # noqa: BLE001 - onnxruntime raises its own Fail/InvalidGraph/... types
        raise ModelError(f"{path} is not a loadable ONNX model ({type(e).__name__}: {e})") from None


class PoseModel:
    """An onnxruntime session of a pose model, its card, and a seeded mask generator."""

    def __init__(
        self, session, card: ModelCard, *, seed: int = 0, path: Path | None = None, stream_session=None
    ) -> None:
        self.session = session
        self.card = card
        self.path = path
        self.stream_session = stream_session
        self.rng = np.random.default_rng(seed)
        self._check_interface()

    @classmethod
    def load(
        cls,
        path: str | Path = DEFAULT_MODEL_DIR,
        *,
        threads: int = 1,
        seed: int = 0,
        onnx_file: str | Path | None = None,
        verify_sha256: bool = True,
        stream: bool = True,
    ) -> PoseModel:
        """Load ``path`` (a model folder, or its model.json / .onnx).

        threads: onnxruntime intra-op threads (default 1: one model call per core; inter-op is 1);
        seed: of the MC-dropout masks; onnx_file: run this ONNX file with the folder's card instead
        of the card's own file (e.g. an int8 copy; the sha256 check and the streaming graph are then
        skipped); stream: also load the folder's streaming graph when its card names one.
        """
        card_path, folder = _resolve(path)
        if not card_path.is_file():
            raise ModelError(f"pose model {folder}: no model.json (the model card) there")
        try:
            doc = json.loads(card_path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise ModelError(f"{card_path} is not valid JSON ({e})") from None
        card = ModelCard.from_dict(doc, str(card_path))
        if threads < 1:
            raise ModelError(f"threads must be ≥ 1 (got {threads})")
        if onnx_file is not None:
            return cls(_session(Path(onnx_file), threads), card, seed=seed, path=Path(onnx_file))
        check = card.sha256 if verify_sha256 else None
        onnx_path = _checked_file(folder, card.file, check)
        stream_session = None
        if stream and card.stream_file:
            check = card.stream_sha256 if verify_sha256 else None
            stream_session = _session(_checked_file(folder, card.stream_file, check), threads)
        return cls(_session(onnx_path, threads), card, seed=seed, path=onnx_path, stream_session=stream_session)

    # --- interface

    def _check_interface(self) -> None:
        c = self.card
        ins = {i.name: i for i in self.session.get_inputs()}
        outs = [o.name for o in self.session.get_outputs()]
        where = str(self.path or c.model_id)
        want_in = {c.x_input: N_INPUTS, c.mask_input: c.hidden}
        if set(ins) != set(want_in):
            raise ModelError(f"{where}: inputs {sorted(ins)}, expected {sorted(want_in)} (x [B,T,30], mask [B,T,H])")
        for name, width in want_in.items():
            shape = ins[name].shape
            if len(shape) != 3 or (isinstance(shape[2], int) and shape[2] != width):
                raise ModelError(f"{where}: input {name} has shape {shape}, expected [B, T, {width}]")
        if outs[:2] != ["mu", "logsig"]:
            raise ModelError(f"{where}: outputs {outs}, expected mu and logsig (each [B, T, 45])")
        for o in self.session.get_outputs()[:2]:
            if len(o.shape) != 3 or (isinstance(o.shape[2], int) and o.shape[2] != N_OUTPUTS):
                raise ModelError(f"{where}: output {o.name} has shape {o.shape}, expected [B, T, {N_OUTPUTS}]")

    @property
    def model_id(self) -> str:
        return self.card.model_id

    @property
    def hidden(self) -> int:
        return self.card.hidden

    @property
    def layers(self) -> int:
        """L, stacked LSTM layers (from the streaming graph's state input; 0 without one)."""
        if self.stream_session is None:
            return 0
        return int(self.stream_session.get_inputs()[4].shape[0])

    # --- running

    def mask(self, B: int, T: int, rng: np.random.Generator | None = None) -> np.ndarray:
        """float32 [B, T, H] MC-dropout mask: each element 1/(1-p) with probability 1-p, else 0."""
        g = self.rng if rng is None else rng
        p = self.card.dropout_p
        keep = g.random((B, T, self.card.hidden), dtype=np.float32) >= np.float32(p)
        return keep.astype(np.float32) * np.float32(1.0 / (1.0 - p))

    def run(self, x: np.ndarray, mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(mu, logsig) float32 [B, T, 45] for x [B, T, 30]; mask [B, T, H] or None (deterministic)."""
        x = np.ascontiguousarray(x, dtype=np.float32)
        if x.ndim != 3 or x.shape[2] != N_INPUTS:
            raise ModelError(f"pose model input x has shape {x.shape}, expected [B, T, {N_INPUTS}]")
        B, T, _ = x.shape
        if mask is None:
            mask = np.ones((B, T, self.card.hidden), np.float32)
        else:
            mask = np.ascontiguousarray(mask, dtype=np.float32)
            if mask.shape != (B, T, self.card.hidden):
                raise ModelError(f"mask has shape {mask.shape}, expected {(B, T, self.card.hidden)}")
        mu, logsig = self.session.run(["mu", "logsig"], {self.card.x_input: x, self.card.mask_input: mask})
        return mu, logsig

    def mc_run(self, x: np.ndarray, mask: bool = True, fixed: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """run() with a fresh MC-dropout mask per row (``mask=False``: deterministic; ``fixed``: one mask per row
        for all its frames, variational dropout); the callable that uncertainty.mc_dropout takes."""
        x = np.asarray(x, dtype=np.float32)
        if not mask:
            return self.run(x, None)
        B, T = x.shape[:2]
        m = np.broadcast_to(self.mask(B, 1), (B, T, self.hidden)) if fixed else self.mask(B, T)
        return self.run(x, m)

    def run_stream(self, x_now, mask_now, x_ahead, mask_ahead, h0, c0):
        """The streaming graph (imocap/train/stream.py): x [B, h|F, 30], masks [B, h|F, H], h0, c0 [L, B, H]
        → (mu, logsig [B, h, 45], h1, c1 [L, B, H]). Raises ModelError if the model has none."""
        if self.stream_session is None:
            raise ModelError(f"pose model {self.model_id} has no streaming graph (imocap train export-stream adds one)")
        feed = {
            "x_now": np.ascontiguousarray(x_now, np.float32),
            "mask_now": np.ascontiguousarray(mask_now, np.float32),
            "x_ahead": np.ascontiguousarray(x_ahead, np.float32),
            "mask_ahead": np.ascontiguousarray(mask_ahead, np.float32),
            "h0": np.ascontiguousarray(h0, np.float32),
            "c0": np.ascontiguousarray(c0, np.float32),
        }
        return tuple(self.stream_session.run(["mu", "logsig", "h1", "c1"], feed))

    def streamer(self, samples: int, masks: str = "fixed", calibrated: bool = True):
        """McStream of this model with M = ``samples`` passes and ``masks`` (uncertainty.MASK_MODES), σ scaled by
        the card's σ calibration unless ``calibrated`` is False; None if it has no streaming graph."""
        from imocap.core.pose.uncertainty import McStream

        if self.stream_session is None:
            return None
        return McStream(self.run_stream, self.mask, samples, self.layers, self.hidden, masks, self.scale(calibrated))

    def scale(self, calibrated: bool = True) -> np.ndarray | None:
        """[45] σ factors of the card's σ calibration (None: none, or not ``calibrated``)."""
        s = self.card.sigma_scale
        return np.asarray(s) if calibrated and s is not None else None


#: The online scheduler's engines: ``stream`` (the streaming graph), ``window`` (the whole window recomputed per
#: call, the thesis' way), ``auto`` (stream when the model folder has a streaming graph, else window).
ENGINES = ("auto", "stream", "window")


def engine_kind(model: PoseModel, kind: str = "auto") -> str:
    """What ``kind`` (ENGINES) runs for ``model``: ``stream`` unless ``window`` is asked or the model has no
    streaming graph."""
    return "stream" if kind != "window" and model.stream_session is not None else "window"


def engine(model: PoseModel, samples: int, kind: str = "auto", masks: str = "fixed", calibrated: bool = True):
    """The estimator :class:`imocap.core.pose.online.OnlineScheduler` takes for ``model`` with M = ``samples``:
    a McStream (``stream``) or ``lambda x, keep: mc_dropout(...)`` (``window``: the masks drawn per call, fixed
    along the window or fresh per frame); ``masks``: uncertainty.MASK_MODES; see ENGINES. σ is scaled by the
    card's σ calibration when it has one and ``calibrated``."""
    from imocap.core.pose.uncertainty import mc_dropout

    if kind not in ENGINES:
        raise ModelError(f"engine {kind!r} is not one of {', '.join(ENGINES)}")
    if kind == "stream" and model.stream_session is None:
        raise ModelError(f"pose model {model.model_id} has no streaming graph (imocap train export-stream adds one)")
    if engine_kind(model, kind) == "stream":
        return model.streamer(samples, masks, calibrated)
    scale, fixed = model.scale(calibrated), masks == "fixed"
    return lambda x, keep: mc_dropout(lambda xx, st: model.mc_run(xx, st, fixed), x, samples, keep, scale)


def quantize_int8(src: str | Path, dst: str | Path) -> Path:
    """Write an int8 (dynamic, QInt8 weights) copy of the ONNX file ``src`` to ``dst``.

    Error and speed of int8: docs/pose-runtime-notes.md §3.
    """
    import logging

    from onnxruntime.quantization import QuantType, quantize_dynamic

    root = logging.getLogger()
    level = root.level
    root.setLevel(logging.ERROR)  # "Please consider to run pre-processing before quantization."
    try:
        quantize_dynamic(str(src), str(dst), weight_type=QuantType.QInt8)
    finally:
        root.setLevel(level)
    return Path(dst)
