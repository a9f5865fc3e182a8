"""The ingest's pipeline without processes: datasheet scaling, stored calibration, NaN for absent
fields, batching, configuration errors (fast; no router)."""

from __future__ import annotations

import numpy as np
import pytest

from imocap.bus.config import ConfigError
from imocap.core.calibration.triad import SensorCalibration, TriadCalibration, save_calibration
from imocap.core.hub.decoder import HubDecoder
from imocap.core.hub.frame import encode_frames
from imocap.core.hub.parts import part_model
from services.ingest.config import load_ingest_config, parse_nodes_spec
from services.ingest.pipeline import IngestPipeline


def _frames(F=25, status=3):
    return encode_frames(
        seq=np.arange(F),
        time_us=np.arange(F) * 1000,
        node_ids=[1, 2],
        acc=np.full((F, 2, 3), 2048),
        gyr=np.full((F, 2, 3), 164),
        mag=np.full((F, 2, 3), 410),
        temp=np.full((F, 2), 1634),
        status=np.where(np.arange(F)[:, None] % 2 == 0, status, status & ~1) * np.ones((1, 2), int),
    ).tobytes()


def test_counts_become_si_by_the_datasheet_and_batches_hold_10_samples():
    cfg = load_ingest_config({}, {}, port="x", nodes="1=left_wrist,2=demo/s02:head")
    pipe = IngestPipeline(cfg)
    out = pipe.process(HubDecoder().feed(_frames(), 5))
    assert [(b.subject, b.sensor, len(b)) for b in out] == [
        ("demo/s01", "left_wrist", 10),
        ("demo/s01", "left_wrist", 10),
        ("demo/s02", "head", 10),
        ("demo/s02", "head", 10),
    ]
    p = part_model()
    b = out[0]
    assert np.allclose(b.acc, 2048 * p.acc_lsb) and np.allclose(b.acc[0, 0], 9.80665)
    assert np.allclose(b.gyr[0, 0], np.radians(10.0)) and np.allclose(b.temp, 30.0, atol=0.01)
    assert np.all(np.isnan(b.mag[1::2])) and np.allclose(b.mag[::2], 410 * p.mag_lsb)
    rest = pipe.flush_all()
    assert [len(b) for b in rest] == [5, 5] and not rest[0].calibrated


def test_stored_calibration_is_applied_per_sensor(tmp_path):
    S = np.diag([1.1, 0.9, 1.0])
    cal = SensorCalibration(acc=TriadCalibration(S=S, b=[0.1, 0.0, -0.2]))
    path = save_calibration(tmp_path / "cal.json", {"left_wrist": cal})
    cfg = load_ingest_config({}, {}, port="x", nodes="1=left_wrist,2=head", calibration=str(path))
    from services.ingest.service import load_calibrations

    out = IngestPipeline(cfg, load_calibrations(cfg)).process(HubDecoder().feed(_frames(10), 5))
    lw, head = out
    y = 2048 * part_model().acc_lsb
    assert lw.calibrated and not head.calibrated
    assert np.allclose(lw.acc[0], np.linalg.solve(S, np.full(3, y) - [0.1, 0.0, -0.2]))
    assert np.allclose(head.acc[0], y)


def test_node_error_records_are_nan_and_unknown_nodes_are_counted():
    cfg = load_ingest_config({}, {}, port="x", nodes="1=a")
    pipe = IngestPipeline(cfg)
    out = pipe.process(HubDecoder().feed(_frames(10, status=0x20 | 3), 5))
    assert np.all(np.isnan(out[0].acc)) and pipe.unknown_nodes == {2} and pipe.unknown_records == 10


def test_node_specs_and_configuration_errors():
    assert parse_nodes_spec("1=left_wrist, 2=a/b:head") == {
        "1": {"sensor": "left_wrist"},
        "2": {"subject": "a/b", "sensor": "head"},
    }
    with pytest.raises(ConfigError, match="both demo/s01 head"):
        load_ingest_config({}, {}, port="x", nodes="1=head,2=head")
    with pytest.raises(ConfigError, match="no hub port"):
        load_ingest_config({}, {})
    with pytest.raises(ConfigError, match="unknown ingest setting"):
        load_ingest_config({"ingest": {"prot": "x"}}, {})
    cfg = load_ingest_config(
        {"ingest": {"port": "/dev/ttyUSB0", "nodes": {"4": {"sensor": "pelvis", "part": "mpu9150"}}}},
        {"IMOCAP_INGEST_PORT": "socket://h:1"},
    )
    assert cfg.port == "socket://h:1" and cfg.nodes[4].part.name == "mpu9150"


def test_the_example_configuration_loads():
    from pathlib import Path

    from imocap.bus.config import bus_config, read_file

    doc = read_file(Path(__file__).resolve().parents[3] / "services" / "ingest" / "example.json5")
    assert len(load_ingest_config(doc, {}).nodes) == 6 and bus_config(doc, {}).connect == ("tcp/127.0.0.1:7447",)


def test_ble_notifications_reach_the_same_pipeline_as_hub_frames():
    import threading

    from imocap.core.hub import ble
    from services.ingest.ble_source import BleSource
    from services.ingest.config import BleNode

    src = BleSource((BleNode("C0:FF:EE:00:00:07", 7),), threading.Event())  # not started: no radio here
    for seq in range(3):
        src.packets.put(
            (
                7,
                ble.encode_packet(
                    node_id=7,
                    seq=seq,
                    t0_us=seq * 20_000,
                    dt_us=5000,
                    acc=np.full((4, 3), 2048),
                    gyr=np.zeros((4, 3)),
                    mag=np.zeros((4, 3)),
                ),
                1,
            )
        )
    fr = src.drain()
    assert fr.n_frames == 12 and np.array_equal(fr.t_ns, np.arange(12) * 5_000_000)
    cfg = load_ingest_config({}, {}, port="x", nodes="7=head")
    out = IngestPipeline(cfg).process(fr)
    assert len(out) == 1 and len(out[0]) == 10 and np.allclose(out[0].acc[:, 0], 9.80665)
