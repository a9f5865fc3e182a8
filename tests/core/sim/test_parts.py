"""Named parts: datasheet LSB sizes, full scale, quantisation and saturation of the synthetic outputs."""

import numpy as np
import pytest
from sim_motions import lively, spinning_pelvis

from imocap.core.sim import ErrorConfig, synthesize_recording
from imocap.core.sim.parts import G0, get_part


def test_lsb_sizes_match_datasheet_sensitivities():
    icm = get_part("icm20602")  # ±16 g, ±2000 °/s by default
    assert icm.acc.lsb == pytest.approx(G0 / 2048.0)
    assert icm.gyr.lsb == pytest.approx(np.deg2rad(1 / 16.4))
    assert icm.mag.lsb == pytest.approx(100.0 / 2048.0)  # MMC3416 16-bit: 2048 counts/G
    mpu = get_part("mpu9150", acc_range_g=2, gyr_range_dps=250)
    assert mpu.acc.lsb == pytest.approx(G0 / 16384.0)
    assert mpu.gyr.lsb == pytest.approx(np.deg2rad(1 / 131.0))
    assert mpu.mag.lsb == 0.3  # AK8975
    assert mpu.mag.full_scale == pytest.approx(4095 * 0.3)  # 13-bit: ±1229 µT


def test_quantisation_step_equals_the_lsb():
    spec = get_part("icm20602").gyr
    y = np.linspace(-0.3, 0.3, 100_001)
    q = spec.quantise(y)
    steps = np.diff(np.unique(q))
    assert np.allclose(steps, spec.lsb, rtol=1e-9)
    assert np.abs(q - y).max() <= 0.5 * spec.lsb + 1e-15


def test_saturation_at_full_scale():
    spec = get_part("icm20602", acc_range_g=2).acc
    q = spec.quantise(np.array([-1e3, -19.0, 19.0, 1e3]))
    assert q[0] == -32768 * spec.lsb and q[-1] == 32767 * spec.lsb
    assert spec.full_scale == pytest.approx(2 * G0, rel=1e-4)
    assert np.isnan(spec.quantise(np.array([np.nan]))[0])


def test_recorded_values_are_whole_lsbs():
    rec = synthesize_recording(lively(seconds=2.0), 2.0, 200.0, seed=3)
    part = get_part(rec.meta["part"]["name"])
    for name in ("acc", "gyr", "mag"):
        y = getattr(rec, name)
        counts = y[~np.isnan(y)] / part.triad(name).lsb
        assert np.abs(counts - np.rint(counts)).max() < 1e-6


def test_fast_spin_saturates_a_low_range_gyro():
    rate = 6.0  # rad/s ≈ 344 °/s > ±250 °/s range
    cfg = ErrorConfig.none().but(quantisation=True)
    rec = synthesize_recording(spinning_pelvis(rate), 2.0, 100.0, errors=cfg, gyr_range_dps=250)
    spec = get_part("icm20602", gyr_range_dps=250).gyr
    s = rec.sensors.index("pelvis")
    # pelvis sensor y axis is world up: that axis clips at +32767 LSB (≈ 249.8 °/s)
    assert rec.gyr[:, s, 1].max() == pytest.approx(32767 * spec.lsb)
    assert np.all(rec.gyr[:, s, 1] <= spec.full_scale + 1e-12)


def test_white_noise_sigma_follows_the_noise_density():
    spec = get_part("icm20602").gyr
    # 4 mdps/√Hz over the 500 Hz Nyquist band of a 1 kHz output
    assert spec.noise_sigma(1000.0) == pytest.approx(np.deg2rad(0.004) * np.sqrt(500.0))
    assert get_part("icm20602").mag.noise_sigma(500.0) == pytest.approx(0.15)  # magnetometer: rms per sample


def test_unknown_part_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown sensor part 'bno055'.*icm20602.*mpu9150"):
        get_part("bno055")
    with pytest.raises(ValueError, match="not offered"):
        get_part("icm20602", acc_range_g=3)
