"""Baselines recover noiseless truth where their assumptions hold; the extended file stays readable."""

from __future__ import annotations

import json

import numpy as np

from imocap.core.calibration.baselines import ellipsoid_fit, multi_position_acc
from imocap.core.calibration.board_sim import NOISELESS, simulate_board, truth_calibration
from imocap.core.calibration.gauge import to_acc_gauge
from imocap.core.calibration.result import CalibrationResult, save_result
from imocap.core.calibration.segmentation import segment
from imocap.core.calibration.triad import SensorCalibration, TriadCalibration, load_calibration


def test_ellipsoid_fit_is_exact_on_noiseless_readings():
    rng = np.random.default_rng(1)
    S, b = np.eye(3) + 0.05 * rng.normal(size=(3, 3)), np.array([3.0, -1.0, 0.5])
    x = rng.normal(size=(40, 3))
    x *= 48.6 / np.linalg.norm(x, axis=1, keepdims=True)
    P, b_est = ellipsoid_fit(x @ S.T + b, 48.6)
    np.testing.assert_allclose(b_est, b, atol=1e-9)
    np.testing.assert_allclose(P, np.linalg.inv(S).T @ np.linalg.inv(S), atol=1e-9)


def test_twenty_positions_give_the_gauged_accelerometer():
    rec = simulate_board(2, seed=5, protocol="icosahedron", errors=NOISELESS)
    seg = segment(rec.acc, rec.gyr, rec.mag, rec.rate_hz)
    assert seg.counts()["rest"] == 20
    truth = truth_calibration(rec)
    for s, est in enumerate(multi_position_acc(rec, seg)):
        gauged = to_acc_gauge(truth[rec.sensors[s]]).acc
        np.testing.assert_allclose(est.S, gauged.S, atol=1e-9)
        np.testing.assert_allclose(est.b, gauged.b, atol=1e-9)


def test_the_extended_file_keeps_version_1_and_loads_in_the_old_reader(tmp_path):
    cal = SensorCalibration(acc=TriadCalibration(S=np.diag([1.01, 0.99, 1.0]), b=[0.1, 0.0, -0.1]))
    unc = {"acc": {"sigma_static": [0.01] * 3, "sigma_dynamic": [0.03] * 3, "b_std": [0.001] * 3}}
    path = save_result(tmp_path / "c.json", CalibrationResult("weak", {"s0": cal}, {"s0": unc}, {"seed": 1}))
    doc = json.loads(path.read_text())
    assert doc["version"] == 1 and doc["provenance"] == {"method": "weak", "seed": 1}
    loaded = load_calibration(path)["s0"]
    np.testing.assert_allclose(loaded.acc.S, cal.acc.S)
    np.testing.assert_allclose(loaded.acc.sigma, [0.01] * 3)
    assert doc["sensors"]["s0"]["acc"]["sigma_dynamic"] == [0.03] * 3
