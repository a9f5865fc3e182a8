"""The online scheduler's streaming engine on the shipped model (real onnxruntime sessions).

The streaming engine carries each subject's forward-LSTM state between calls (imocap/train/stream.py), so its
output is not the window engine's; these tests hold its bookkeeping exact and its first call equal to the
offline model.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from imocap.core.pose import features
from imocap.core.pose.online import OnlineScheduler, PoseFlag, WindowParams
from imocap.core.pose.uncertainty import McStream
from imocap.runtime.pose_model import DEFAULT_MODEL_DIR, PoseModel

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "core" / "pose"))
from pose_helpers import SENSORS, segment_motion  # noqa: E402

pytestmark = pytest.mark.skipif(not (DEFAULT_MODEL_DIR / "stream.onnx").is_file(), reason="no streaming graph")
P, F, H = 20, 6, 4


@pytest.fixture(scope="module")
def model():
    return PoseModel.load(DEFAULT_MODEL_DIR, seed=0)


def _run(model, streams, chunk, samples=1, seed=0, masks="frame"):
    """{subject: PoseFrames}: push every subject's frames in messages of ``chunk`` frames, step, flush."""
    model.rng = np.random.default_rng(seed)
    sched = OnlineScheduler(model.streamer(samples, masks), WindowParams(past=P, future=F, hop=H, samples=samples))
    got = {k: [] for k in streams}
    T = max(len(q) for q in streams.values())
    for a in range(0, T, chunk):
        for k, q in streams.items():
            if a < len(q):
                b = min(len(q), a + chunk)
                sched.push(k, np.arange(a, b) * 1000, q[a:b], SENSORS)
        for k, fr in sched.step().items():
            got[k].append(fr)
    for k in streams:
        fr = sched.flush(k)
        if fr is not None:
            got[k].append(fr)
    assert sched.streaming
    return {k: type(v[0]).concat(v) for k, v in got.items()}


def test_every_frame_is_emitted_once_in_order(model):
    streams = {f"demo/s{i}": segment_motion(41 + 9 * i, seed=i) for i in range(3)}
    out = _run(model, streams, chunk=3)
    for k, q in streams.items():
        T = len(q)
        assert out[k].index.tolist() == list(range(T))
        assert np.array_equal(out[k].q_world_from_root, q[:, 5])
        warm = (out[k].flags & PoseFlag.WARMING_UP) != 0
        assert warm.tolist() == [(i < P - 1) or (i > T - 1 - F) for i in range(T)]


def test_message_sizes_and_batching_do_not_change_the_output(model):
    streams = {f"demo/s{i}": segment_motion(50, seed=10 + i) for i in range(3)}
    together = _run(model, streams, chunk=7)
    for k, q in streams.items():
        alone = _run(model, {k: q}, chunk=1)[k]
        np.testing.assert_allclose(together[k].mu, alone.mu, atol=2e-5)
        np.testing.assert_allclose(together[k].sigma_aleatoric, alone.sigma_aleatoric, atol=2e-5)


def test_the_first_call_is_the_offline_model_on_its_frames(model):
    q = segment_motion(H + F, seed=4)
    sched = OnlineScheduler(model.streamer(1, calibrated=False), WindowParams(past=P, future=F, hop=H, samples=1))
    sched.push("a/b", np.arange(H + F), q, SENSORS)
    fr = sched.step()["a/b"]
    x = features.model_inputs(q, "6param", SENSORS)
    mu, logsig = model.run(x[None])
    np.testing.assert_allclose(fr.mu, mu[0, :H], atol=1e-5)
    np.testing.assert_allclose(fr.sigma_aleatoric, np.exp(logsig[0, :H]), rtol=1e-4)
    assert np.all(fr.sigma_epistemic == 0)


def test_mc_passes_give_an_epistemic_sigma_and_a_seed_repeats_them(model):
    streams = {"a/b": segment_motion(40, seed=7)}
    a, b = _run(model, streams, 5, samples=4, seed=1)["a/b"], _run(model, streams, 5, samples=4, seed=1)["a/b"]
    assert np.array_equal(a.mu, b.mu) and np.array_equal(a.sigma_epistemic, b.sigma_epistemic)
    assert np.all(a.sigma_epistemic > 0)


def test_the_state_has_one_slot_per_layer_and_pass(model):
    st = McStream(model.run_stream, model.mask, 3, model.layers, model.hidden, masks="frame")
    assert st.initial().hc.shape == (2, model.layers, 3, model.hidden) and st.initial().mask is None
    fixed = McStream(model.run_stream, model.mask, 3, model.layers, model.hidden, masks="fixed").initial()
    assert fixed.mask.shape == (3, model.hidden) and set(np.unique(fixed.mask)) <= {0.0, 1.0 / 0.8}
    with pytest.raises(ValueError, match="masks"):
        McStream(model.run_stream, model.mask, 3, model.layers, model.hidden, masks="each")


def _jitter(mu):
    return float(np.abs(np.diff(mu, n=3, axis=0)).mean())


def test_fixed_masks_give_smoother_passes_than_fresh_masks_per_frame(model):
    """With one mask per pass (variational dropout) the mean of the passes no longer wobbles from frame to frame."""
    streams = {"a/b": segment_motion(120, seed=5)}
    frame = _run(model, streams, 5, samples=8, seed=2)["a/b"]
    fixed = _run(model, streams, 5, samples=8, seed=2, masks="fixed")["a/b"]
    det = _run(model, streams, 5, samples=1)["a/b"]
    # measured: deterministic 0.0152, fresh masks 0.0179, fixed masks 0.0136 rad per frame³
    assert _jitter(fixed.mu) < 0.9 * _jitter(frame.mu)
    assert _jitter(fixed.mu) < 1.1 * _jitter(det.mu)
    assert np.all(fixed.sigma_epistemic > 0)
