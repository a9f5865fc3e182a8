"""The benchmark's metrics are 0 for the true calibration on noiseless data and large without calibration."""

from __future__ import annotations

from imocap.bench.calibration import gyro_drift_deg, linear_acc_error
from imocap.core.calibration.board_sim import NOISELESS, simulate_board, truth_calibration
from imocap.core.calibration.evaluation import output_errors
from imocap.core.calibration.gauge import to_acc_gauge
from imocap.core.calibration.triad import SensorCalibration


def test_true_calibration_scores_zero_and_none_does_not():
    test = simulate_board(2, seed=6, protocol="test", errors=NOISELESS)
    truth = {n: to_acc_gauge(c) for n, c in truth_calibration(test).items()}
    none = {n: SensorCalibration() for n in test.sensors}
    assert gyro_drift_deg(truth, test) < 1e-3  # trapezoid integration of exact samples over 43 s
    assert linear_acc_error(truth, test) < 1e-12
    assert all(v["mae_axis"] < 1e-9 for v in output_errors(truth, test).values())
    assert gyro_drift_deg(none, test) > 0.5 and linear_acc_error(none, test) > 0.01
