import numpy as np
import pytest

from imocap.core.calibration.triad import (
    CalibrationError,
    SensorCalibration,
    TriadCalibration,
    load_calibration,
    save_calibration,
)


def test_apply_inverts_the_sensor_model():
    rng = np.random.default_rng(0)
    S = np.eye(3) + 0.05 * rng.normal(size=(3, 3))
    b = rng.normal(size=3)
    cal = TriadCalibration(S, b)
    x = rng.normal(size=(100, 3)) * 9.81
    assert np.allclose(cal.apply(cal.distort(x)), x, atol=1e-12)


def test_file_round_trip_keeps_parameters(tmp_path):
    cal = {"left_wrist": SensorCalibration(mag=TriadCalibration(2 * np.eye(3), [1.0, 2.0, 3.0], sigma=[0.1] * 3))}
    path = save_calibration(tmp_path / "cal.json", cal)
    back = load_calibration(path)
    assert np.allclose(back["left_wrist"].mag.S, 2 * np.eye(3))
    assert np.allclose(back["left_wrist"].mag.b, [1, 2, 3])
    assert np.allclose(back["left_wrist"].acc.S, np.eye(3))


def test_singular_matrix_is_rejected_with_message():
    with pytest.raises(CalibrationError, match="singular"):
        TriadCalibration(np.zeros((3, 3)))


def test_malformed_file_says_what_is_wrong(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text('{"version": 2}')
    with pytest.raises(CalibrationError, match="version"):
        load_calibration(p)
    p.write_text("{not json")
    with pytest.raises(CalibrationError, match="not valid JSON"):
        load_calibration(p)
