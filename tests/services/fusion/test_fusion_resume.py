"""The replica's resume bookkeeping without a bus: marks, the gap fill from the raw cache, the resume decision,
and saving checkpoints (services/fusion/resume.py), with real filter states, a real bank and real files."""

from __future__ import annotations

import json

import numpy as np

from imocap.bus.codec import Event, ImuSamples
from imocap.bus.service import Counters
from imocap.core.fusion.params import DEFAULT
from imocap.core.fusion.state import Ekf2State
from services.fusion import checkpoint as ckpt
from services.fusion.bank import Block, SensorBank
from services.fusion.resume import Pending, Resume, after_mark

KEY = ("demo/s01", "head")
DT = 1_000_000  # ns, 1 kHz
PARAMS_JSON = json.dumps(DEFAULT.to_dict(), sort_keys=True)


def _batch(t0: int, n: int, rx0: int = 0) -> ImuSamples:
    t = t0 + DT * np.arange(n, dtype=np.int64)
    z = np.zeros((n, 3))
    return ImuSamples(*KEY, t_ns=t, acc=z + [0, 0, 9.81], gyr=z, mag=z + [20, 0, -40], rx_ns=rx0 + t)


def _resume(tmp_path, counters=None, errors=None, **kw) -> Resume:
    args = dict(
        filter="ekf2", filter_id="ekf2/test", params=DEFAULT, params_json=PARAMS_JSON, rate_hz=None,
        max_age_s=60.0, max_gap_s=5.0, counters=counters or Counters(),
        error=(errors if errors is not None else []).append, writer="fusion/test",
    )  # fmt: skip
    args.update(kw)
    return Resume(tmp_path, **args)


def _run_and_save(tmp_path, n_samples: int) -> tuple[SensorBank, Resume]:
    """A sensor fused over ``n_samples`` samples and checkpointed, as a replica leaves it at SIGTERM."""
    r = _resume(tmp_path)
    st = r.start(KEY, [Pending(_batch(0, n_samples), 0)], fetch=lambda *a: [])
    bank = SensorBank()
    bank.add(KEY, st.state)
    b = st.msgs[0].batch
    bank.step({KEY: Block(b.gyr, b.acc, b.mag, b.t_ns)})
    r.published(KEY, b.rx_ns)
    r.save_all(bank)
    return bank, r


def test_a_first_run_initialises_at_the_streams_rate_and_saves_only_moved_states(tmp_path):
    c, errors = Counters(), []
    r = _resume(tmp_path, c, errors)
    assert r.start(KEY, [Pending(_batch(0, 1), 0)], fetch=lambda *a: []) is None  # one sample: rate unknown
    st = r.start(KEY, [Pending(_batch(0, 10), 0)], fetch=lambda *a: [])
    assert st.action == "initialised" and st.rate_hz == 1000.0 and st.event_kind == Event.FILTER_INITIALISED
    assert st.text == "fusion: initialised demo/s01 head at 1000 Hz (no saved state)" and "state_age_s" not in st.values
    bank = SensorBank()
    bank.add(KEY, st.state)
    r.save_all(bank)
    r.save_all(bank)  # nothing moved: not written again
    assert c.get("checkpoints_written") == 1 and c.get("sensors_initialised") == 1 and not errors
    b = _batch(0, 10)
    bank.step({KEY: Block(b.gyr, b.acc, b.mag, b.t_ns)})
    r.save_all(bank)
    assert c.get("checkpoints_written") == 2
    saved = ckpt.load(tmp_path, *KEY)
    assert saved.t_last_ns == int(b.t_ns[-1]) and saved.writer == "fusion/test" and saved.filter == "ekf2/test"


def test_a_restart_skips_what_was_published_fills_the_gap_in_order_and_resumes_the_saved_state(tmp_path):
    bank, r = _run_and_save(tmp_path, 20)  # samples 0..19 fused and published
    c = Counters()
    r2 = _resume(tmp_path, c)
    # the raw history replays samples 10..29, the first live message starts at 40: 30..39 are in the cache
    replay = r2.unpublished(KEY, [Pending(_batch(10 * DT, 10), 0), Pending(_batch(20 * DT, 10), 0)])
    assert [int(m.batch.t_ns[0]) for m in replay] == [20 * DT] and c.get("samples_skipped_already_published") == 10
    asked = []

    def fetch(k, mark, before):  # the cache answers in any order, overlapping, with samples on both sides
        asked.append((k, mark, before))
        return [_batch(35 * DT, 10), _batch(0, 10), _batch(25 * DT, 12), _batch(20 * DT, 10)]

    live = [Pending(_batch(40 * DT, 10), 0)]
    st = r2.start(KEY, r2.unpublished(KEY, live), fetch)
    assert asked == [(KEY, ckpt.Mark(19 * DT, 19 * DT), 40 * DT)]
    t = np.concatenate([m.batch.t_ns for m in st.msgs])
    assert np.array_equal(t, DT * np.arange(20, 50)), "the gap 20..39, then the live message, once each"
    assert c.get("samples_fetched_from_cache") == 20
    assert st.action == "resumed" and st.event_kind == Event.FILTER_RESUMED and st.text.startswith("fusion: resumed")
    saved = bank.state(KEY).to_dict()
    assert all(np.array_equal(v, saved[name]) for name, v in st.state.to_dict().items()), "state not bit for bit"
    # the replayed history after the fill is already covered by the new mark
    assert r2.unpublished(KEY, [Pending(_batch(30 * DT, 10), 0)]) == []


def test_an_old_or_foreign_checkpoint_is_reinitialised_with_a_reason_and_a_bad_file_is_reported(tmp_path):
    _run_and_save(tmp_path, 20)
    st = _resume(tmp_path, max_age_s=0.0).start(KEY, [Pending(_batch(20 * DT, 10), 0)], fetch=lambda *a: [])
    assert st.action == "reinitialised" and "too old" in st.decision.reason
    assert st.event_kind == Event.FILTER_REINITIALISED and {"state_age_s", "hub_gap_s"} <= set(st.values)
    assert st.text.startswith("fusion: re-initialised demo/s01 head at 1000 Hz (saved state too old")
    other = _resume(tmp_path, params_json="{}").start(KEY, [Pending(_batch(20 * DT, 10), 0)], fetch=lambda *a: [])
    assert other.action == "reinitialised" and "other filter parameters" in other.decision.reason
    ckpt.path_for(tmp_path, *KEY).write_bytes(b"garbage")
    errors = []
    st = _resume(tmp_path, errors=errors).start(KEY, [Pending(_batch(0, 10), 0)], fetch=lambda *a: [])
    assert st.action == "initialised" and len(errors) == 1 and "unreadable" in errors[0]


def test_after_mark_keeps_the_samples_between_the_mark_and_the_live_stream_strictly_increasing():
    mark = ckpt.Mark(9 * DT, 0)
    out = after_mark([_batch(15 * DT, 10), _batch(5 * DT, 10), _batch(10 * DT, 10)], mark, 22 * DT)
    assert np.array_equal(np.concatenate([b.t_ns for b in out]), DT * np.arange(10, 22))
    assert after_mark([], mark, 22 * DT) == []


def test_a_format_1_npz_checkpoint_is_still_read(tmp_path):
    st = Ekf2State.initial(1, 1000.0)
    path = ckpt.path_for(tmp_path, *KEY).with_suffix(".npz")
    path.parent.mkdir(parents=True)
    meta = {"format": 1, "t_last_ns": 5, "rx_last_ns": 6, "wall_ns": 7, "filter": "ekf2/0", "writer": "w"}
    arrays = {f"state.{k}": v for k, v in st.to_dict().items()}
    np.savez(path, meta=np.array(json.dumps(meta)), params_json=np.array(PARAMS_JSON), **arrays)
    ck = ckpt.load(tmp_path, *KEY)
    assert (ck.t_last_ns, ck.rx_last_ns, ck.wall_ns, ck.params_json) == (5, 6, 7, PARAMS_JSON)
    assert all(np.array_equal(v, ck.state.to_dict()[k]) for k, v in st.to_dict().items())


def test_a_checkpoint_saved_from_the_packed_row_is_the_file_of_the_unpacked_state(tmp_path):
    bank = SensorBank()
    bank.add(KEY, Ekf2State.initial(1, 1000.0))
    z = np.zeros((20, 3))
    bank.step({KEY: Block(z + 0.01, z + [0.0, 0.0, 9.81], z + [20.0, 0.0, -40.0], np.arange(20) * 10**6)})
    meta = dict(subject=KEY[0], sensor=KEY[1], t_last_ns=19, rx_last_ns=4, wall_ns=7, filter="f", params_json="{}")
    files = []
    for i, state in enumerate((bank.packed(KEY), bank.state(KEY))):
        path = ckpt.save(tmp_path / str(i), ckpt.Checkpoint(state=state, **meta))
        files.append(path.read_bytes())
    assert files[0] == files[1]
    back = ckpt.load(tmp_path / "0", *KEY).state
    assert all(np.array_equal(v, back.to_dict()[k]) for k, v in bank.state(KEY).to_dict().items())
