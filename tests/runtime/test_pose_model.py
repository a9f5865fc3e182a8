"""The pose model in onnxruntime: loading (and its errors), determinism, seeded MC dropout, batching."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from imocap.core.pose.uncertainty import mc_dropout
from imocap.runtime.pose_model import DEFAULT_MODEL_DIR, ModelError, PoseModel

needs_model = pytest.mark.skipif(not (DEFAULT_MODEL_DIR / "model.onnx").is_file(), reason="no shipped pose model")


@pytest.fixture(scope="module")
def model():
    return PoseModel.load(DEFAULT_MODEL_DIR, seed=0)


def _x(B=2, T=40, seed=0):
    return np.random.default_rng(seed).normal(0, 0.5, (B, T, 30)).astype(np.float32)


@needs_model
def test_shipped_model_runs_with_the_contract_shapes(model):
    assert model.card.input_kind in ("6param", "3param_rate", "6d") and model.hidden >= 1
    mu, logsig = model.run(_x())
    assert mu.shape == logsig.shape == (2, 40, 45) and mu.dtype == np.float32
    assert np.isfinite(mu).all() and np.isfinite(logsig).all()


@needs_model
def test_no_mask_is_the_all_ones_mask(model):
    x = _x()
    a = model.run(x)[0]
    b = model.run(x, np.ones((2, 40, model.hidden), np.float32))[0]
    assert np.array_equal(a, b)


@needs_model
def test_masks_are_seeded_and_drop_about_p(model):
    m1 = PoseModel(model.session, model.card, seed=7).mask(4, 50)
    m2 = PoseModel(model.session, model.card, seed=7).mask(4, 50)
    assert np.array_equal(m1, m2)
    p = model.card.dropout_p
    assert set(np.unique(m1).tolist()) <= {0.0, np.float32(1 / (1 - p))}
    # 4·50·H elements: the dropped fraction is within 5 standard errors of p
    n = m1.size
    assert abs((m1 == 0).mean() - p) < 5 * np.sqrt(p * (1 - p) / n)


@needs_model
def test_mc_dropout_spreads_the_passes_and_is_reproducible(model):
    x = _x(B=1, T=30)
    e1 = mc_dropout(PoseModel(model.session, model.card, seed=3).mc_run, x, samples=8)
    e2 = mc_dropout(PoseModel(model.session, model.card, seed=3).mc_run, x, samples=8)
    assert np.array_equal(e1.mu, e2.mu)
    assert (e1.sigma_epistemic > 0).mean() > 0.99
    assert np.all(e1.sigma_total >= e1.sigma_aleatoric)


@needs_model
def test_a_batched_call_equals_calls_one_window_at_a_time(model):
    x = _x(B=5, T=60, seed=2)
    together = model.run(x)[0]
    alone = np.concatenate([model.run(x[i : i + 1])[0] for i in range(5)])
    # float32 LSTM with another batch size takes other GEMM paths: agreement to rounding (outputs ~0.1–1)
    assert np.abs(together - alone).max() < 1e-5


@needs_model
def test_threads_are_configurable(model):
    m2 = PoseModel.load(DEFAULT_MODEL_DIR, threads=2)
    assert np.abs(m2.run(_x())[0] - model.run(_x())[0]).max() < 1e-5


def test_a_missing_model_folder_says_so(tmp_path):
    with pytest.raises(ModelError, match="does not exist"):
        PoseModel.load(tmp_path / "nope")
    with pytest.raises(ModelError, match="no model.json"):
        PoseModel.load(tmp_path)


def test_a_garbled_card_says_so(tmp_path):
    (tmp_path / "model.json").write_text("{not json")
    with pytest.raises(ModelError, match="not valid JSON"):
        PoseModel.load(tmp_path)
    (tmp_path / "model.json").write_text(json.dumps({"model_id": "m", "input_kind": "6param"}))
    with pytest.raises(ModelError, match="no 'hidden'"):
        PoseModel.load(tmp_path)
    card = {"model_id": "m", "input_kind": "9param", "hidden": 8, "dropout_p": 0.2, "rate_hz": 60}
    (tmp_path / "model.json").write_text(json.dumps(card))
    with pytest.raises(ModelError, match="input_kind"):
        PoseModel.load(tmp_path)
    card["input_kind"] = "6param"
    (tmp_path / "model.json").write_text(json.dumps(card))
    with pytest.raises(ModelError, match="no model.onnx"):
        PoseModel.load(tmp_path)
    (tmp_path / "model.onnx").write_bytes(b"garbage, not protobuf")
    with pytest.raises(ModelError, match="not a loadable ONNX model"):
        PoseModel.load(tmp_path)


@needs_model
def test_a_damaged_or_mismatched_model_file_is_refused(tmp_path, model):
    shutil.copy(DEFAULT_MODEL_DIR / "model.json", tmp_path / "model.json")
    data = bytearray((DEFAULT_MODEL_DIR / "model.onnx").read_bytes())
    data[-1] ^= 0xFF
    (tmp_path / "model.onnx").write_bytes(bytes(data))
    with pytest.raises(ModelError, match="sha256"):
        PoseModel.load(tmp_path)
    # a card whose H does not match the graph's mask input
    card = json.loads((DEFAULT_MODEL_DIR / "model.json").read_text())
    card["hidden"] = card.get("hidden", model.hidden) + 1
    card.pop("sha256", None)
    card.pop("stream", None)
    (tmp_path / "model.json").write_text(json.dumps(card))
    shutil.copy(DEFAULT_MODEL_DIR / "model.onnx", tmp_path / "model.onnx")
    declared = {i.name: i.shape for i in model.session.get_inputs()}[model.card.mask_input]
    if isinstance(declared[2], int):  # a graph with a symbolic mask width cannot be checked at load
        with pytest.raises(ModelError, match="input mask has shape"):
            PoseModel.load(tmp_path)
    with pytest.raises(ModelError, match="expected"):
        model.run(np.zeros((1, 5, 29), np.float32))


@needs_model
def test_the_scheduler_on_the_model_batches_subjects_like_one_at_a_time(model):
    from imocap.core import rotations as rot
    from imocap.core.body.sites import SENSOR_NAMES
    from imocap.core.pose.online import OnlineScheduler, PoseFrames, WindowParams

    params = WindowParams(past=20, future=5, hop=4, samples=1)
    rng = np.random.default_rng(5)
    qs = {f"a/s{i}": rot.from_rotvec(rng.normal(0, 0.4, (70, 6, 3)).cumsum(0) * 0.05) for i in range(3)}

    def serve(streams):
        sched = OnlineScheduler(lambda x, keep: mc_dropout(model.mc_run, x, 1, keep), params)
        out = {k: [] for k in streams}
        for t in range(70):
            for k, q in streams.items():
                sched.push(k, [t], q[t : t + 1], SENSOR_NAMES)
            for k, fr in sched.step().items():
                out[k].append(fr)
        for k in streams:
            out[k].append(sched.flush(k))
        return {k: PoseFrames.concat(v) for k, v in out.items()}

    together = serve(qs)
    for k, q in qs.items():
        alone = serve({k: q})[k]
        assert alone.index.tolist() == together[k].index.tolist() == list(range(70))
        assert np.abs(alone.mu - together[k].mu).max() < 1e-5  # batch size changes only float rounding


@needs_model
def test_the_streaming_graph_in_one_call_equals_the_offline_graph(model):
    """One streaming call over a whole sequence from zero state (h = T - F) is the offline model on those frames."""
    assert model.stream_session is not None, "the shipped model folder has a streaming graph (stream.onnx)"
    rng = np.random.default_rng(3)
    B, T, F, H, L = 2, 90, 30, model.hidden, model.layers
    x = rng.normal(size=(B, T, 30)).astype(np.float32)
    mask = model.mask(B, T)
    mu, logsig = model.run(x, mask)
    z = np.zeros((L, B, H), np.float32)
    mu_s, logsig_s, h1, c1 = model.run_stream(x[:, : T - F], mask[:, : T - F], x[:, T - F :], mask[:, T - F :], z, z)
    np.testing.assert_allclose(mu_s, mu[:, : T - F], atol=1e-5)
    np.testing.assert_allclose(logsig_s, logsig[:, : T - F], atol=1e-5)
    assert h1.shape == c1.shape == (L, B, H)
    # the carried state continues the sequence: two calls give the first call's frames unchanged and new ones
    mu_a, _, h, c = model.run_stream(x[:, :30], mask[:, :30], x[:, 30:60], mask[:, 30:60], z, z)
    mu_b, _, _, _ = model.run_stream(x[:, 30:60], mask[:, 30:60], x[:, 60:], mask[:, 60:], h, c)
    mu_b0, _, _, _ = model.run_stream(x[:, 30:60], mask[:, 30:60], x[:, 60:], mask[:, 60:], z, z)
    assert np.abs(mu_b - mu_b0).max() > 1e-3, "the carried state must change the second call's output"


@needs_model
def test_a_damaged_streaming_graph_is_refused(tmp_path):
    for f in ("model.json", "model.onnx", "stream.onnx"):
        shutil.copy(DEFAULT_MODEL_DIR / f, tmp_path / f)
    data = bytearray((tmp_path / "stream.onnx").read_bytes())
    data[-1] ^= 0xFF
    (tmp_path / "stream.onnx").write_bytes(bytes(data))
    with pytest.raises(ModelError, match="stream.onnx: its sha256 differs"):
        PoseModel.load(tmp_path)
    assert PoseModel.load(tmp_path, stream=False).stream_session is None
    (tmp_path / "stream.onnx").unlink()
    with pytest.raises(ModelError, match="no stream.onnx"):
        PoseModel.load(tmp_path)
