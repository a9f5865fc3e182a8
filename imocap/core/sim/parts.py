"""Named sensor parts: full-scale ranges, LSB sizes, noise, bias and tolerances (thesis §3.4).

Two parts are modelled: the InvenSense MPU-9150 (9-axis, baseline EasyIMP system, §3.4.1; its
magnetometer is the embedded AK8975) and the BIONIC node (§3.4.3): InvenSense ICM-20602
(accelerometer + gyroscope) with a MEMSIC MMC3416xPJ magnetometer.

Every number is in SI units of its triad (acc m/s², gyr rad/s, mag µT). The ``SOURCES`` table
below and docs/simulation.md say where each number comes from; datasheet maxima ("±X") are
turned into a per-part random draw with σ = X/3, clipped at ±X (a part inside its specification
with 99.7 % probability). Bias instability is not given by these datasheets; the values are
typical Allan-deviation minima of this sensor class (assumed, marked as such).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

G0 = 9.80665  # m/s² per g: datasheet sensitivities are per standard g
DEG = np.pi / 180.0
MG = 1e-3 * G0  # m/s² per milli-g
UG = 1e-6 * G0  # m/s² per micro-g
GAUSS_UT = 100.0  # µT per gauss


@dataclass(frozen=True)
class TriadSpec:
    """One 3-axis sensor of a part, in the triad's SI unit (m/s², rad/s or µT).

    lsb: value of one output count; count_min/count_max: ADC output range (saturation);
    noise_density: white-noise amplitude spectral density (unit/√Hz; σ per sample = density·√(rate/2)),
    or 0 when the part gives ``noise_rms`` per sample instead (magnetometers); noise_rms: 1-σ white
    noise per sample (unit); scale_tol: sensitivity tolerance (fraction, ±); cross_axis_tol:
    cross-axis sensitivity (fraction, ±), split evenly between misalignment and non-orthogonality;
    bias_tol: initial (turn-on) bias tolerance (unit, ±); bias_tempco_tol: bias change per °C (unit/°C, ±);
    bias_instability: Allan-deviation minimum (flicker floor) of the bias (unit), modelled as a first-order
    Gauss–Markov bias of σ = bias_instability / 0.617 and correlation time bias_tau_s (s) — the
    Allan-deviation peak of such a process is 0.617 σ at an averaging time of 1.9 τ;
    rate_random_walk: bias random-walk density (unit/√s);
    max_rate_hz: highest output data rate.
    """

    name: str
    unit: str
    lsb: float
    count_min: int
    count_max: int
    noise_density: float
    noise_rms: float
    scale_tol: float
    cross_axis_tol: float
    bias_tol: float
    bias_tempco_tol: float
    bias_instability: float
    bias_tau_s: float
    rate_random_walk: float
    max_rate_hz: float

    @property
    def full_scale(self) -> float:
        """Largest positive value before saturation (unit)."""
        return self.count_max * self.lsb

    def noise_sigma(self, rate_hz: float) -> float:
        """1-σ white noise per sample at ``rate_hz`` (unit): density·√(rate/2) (ideal anti-alias at Nyquist)."""
        if self.noise_density > 0:
            return self.noise_density * np.sqrt(rate_hz / 2.0)
        return self.noise_rms

    def to_counts(self, y: np.ndarray) -> np.ndarray:
        """ADC counts (int64) of readings y [...] (unit): rounded to the nearest LSB and saturated."""
        return np.clip(np.rint(np.asarray(y, dtype=float) / self.lsb), self.count_min, self.count_max).astype(np.int64)

    def quantise(self, y: np.ndarray) -> np.ndarray:
        """Readings y [...] as the part outputs them: whole LSBs, saturated at full scale (float, unit).

        NaN stays NaN (an absent sample).
        """
        y = np.asarray(y, dtype=float)
        out = np.clip(np.rint(y / self.lsb), self.count_min, self.count_max) * self.lsb
        return np.where(np.isnan(y), np.nan, out)


@dataclass(frozen=True)
class Part:
    """A sensor node: three triads, a temperature sensor and default sample rates.

    temp_lsb_per_c / temp_offset_c: temperature sensor scale (counts/°C) and the reading at 0 counts (°C);
    default_rate_hz: acc/gyr rate of the system in the thesis; default_mag_rate_hz: its magnetometer rate.
    """

    name: str
    description: str
    acc: TriadSpec
    gyr: TriadSpec
    mag: TriadSpec
    temp_lsb_per_c: float
    temp_offset_c: float
    default_rate_hz: float
    default_mag_rate_hz: float

    def triad(self, name: str) -> TriadSpec:
        return {"acc": self.acc, "gyr": self.gyr, "mag": self.mag}[name]

    def quantise_temp(self, temp_c: np.ndarray) -> np.ndarray:
        """Temperature readings (°C) rounded to the temperature sensor's LSB."""
        return np.rint((np.asarray(temp_c) - self.temp_offset_c) * self.temp_lsb_per_c) / self.temp_lsb_per_c + (
            self.temp_offset_c
        )

    def to_json(self) -> dict:
        return asdict(self)


#: Gyroscope sensitivity (LSB per °/s) of both InvenSense parts for each full-scale range (dps).
_GYRO_SENS = {250: 131.0, 500: 65.5, 1000: 32.8, 2000: 16.4}
#: Accelerometer sensitivity (LSB per g) for each full-scale range (g).
_ACC_SENS = {2: 16384.0, 4: 8192.0, 8: 4096.0, 16: 2048.0}


def _acc_lsb(range_g: int) -> float:
    if range_g not in _ACC_SENS:
        raise ValueError(f"accelerometer range ±{range_g} g is not offered (choose {sorted(_ACC_SENS)})")
    return G0 / _ACC_SENS[range_g]


def _gyr_lsb(range_dps: int) -> float:
    if range_dps not in _GYRO_SENS:
        raise ValueError(f"gyroscope range ±{range_dps} °/s is not offered (choose {sorted(_GYRO_SENS)})")
    return DEG / _GYRO_SENS[range_dps]


def icm20602_mmc3416(acc_range_g: int = 16, gyr_range_dps: int = 2000) -> Part:
    """BIONIC node (§3.4.3): ICM-20602 accelerometer/gyroscope + MMC3416xPJ magnetometer (16-bit mode)."""
    acc = TriadSpec(
        name="acc",
        unit="m/s^2",
        lsb=_acc_lsb(acc_range_g),
        count_min=-32768,
        count_max=32767,
        noise_density=100 * UG,  # datasheet: 100 µg/√Hz
        noise_rms=0.0,
        scale_tol=0.01,  # sensitivity tolerance ±1 % (recalled, see docs)
        cross_axis_tol=0.02,  # ±2 %
        bias_tol=25 * MG,  # zero-g initial tolerance ±25 mg
        bias_tempco_tol=0.5 * MG,  # zero-g change ±0.5 mg/°C
        bias_instability=40 * UG,  # assumed: Allan minimum of this class ~ 25–40 µg
        bias_tau_s=100.0,
        rate_random_walk=3e-5,  # assumed (m/s²/√s)
        max_rate_hz=4000.0,
    )
    gyr = TriadSpec(
        name="gyr",
        unit="rad/s",
        lsb=_gyr_lsb(gyr_range_dps),
        count_min=-32768,
        count_max=32767,
        noise_density=0.004 * DEG,  # datasheet: 4 mdps/√Hz
        noise_rms=0.0,
        scale_tol=0.01,  # datasheet: sensitivity error ±1 %
        cross_axis_tol=0.02,
        bias_tol=1.0 * DEG,  # initial ZRO tolerance ±1 °/s
        bias_tempco_tol=0.03 * DEG,  # ZRO vs temperature (recalled, see docs)
        bias_instability=4.0 / 3600 * DEG,  # assumed: ~4 °/h
        bias_tau_s=100.0,
        rate_random_walk=1e-5 * DEG,  # assumed (rad/s/√s)
        max_rate_hz=32000.0,
    )
    mag = TriadSpec(
        name="mag",
        unit="uT",
        lsb=GAUSS_UT / 2048.0,  # 16-bit mode: 2048 counts/G (0.49 mG)
        count_min=-32768,
        count_max=32767,  # ±16 G
        noise_density=0.0,
        noise_rms=0.15,  # 1.5 mG total RMS noise
        scale_tol=0.05,  # assumed
        cross_axis_tol=0.02,  # assumed
        bias_tol=1.0,  # residual offset after SET/RESET (assumed, µT)
        bias_tempco_tol=0.0,  # SET/RESET removes offset drift
        bias_instability=0.0,
        bias_tau_s=100.0,
        rate_random_walk=0.0,
        max_rate_hz=800.0,
    )
    return Part(
        name="icm20602_mmc3416",
        description=f"ICM-20602 (±{acc_range_g} g, ±{gyr_range_dps} °/s) + MMC3416xPJ (±16 G), BIONIC node §3.4.3",
        acc=acc,
        gyr=gyr,
        mag=mag,
        temp_lsb_per_c=326.8,
        temp_offset_c=25.0,
        default_rate_hz=1000.0,
        default_mag_rate_hz=500.0,
    )


def mpu9150(acc_range_g: int = 16, gyr_range_dps: int = 2000) -> Part:
    """EasyIMP baseline node (§3.4.1): MPU-9150 (accelerometer, gyroscope, AK8975 magnetometer)."""
    acc = TriadSpec(
        name="acc",
        unit="m/s^2",
        lsb=_acc_lsb(acc_range_g),
        count_min=-32768,
        count_max=32767,
        noise_density=400 * UG,  # datasheet: 400 µg/√Hz
        noise_rms=0.0,
        scale_tol=0.03,  # initial calibration tolerance ±3 %
        cross_axis_tol=0.02,
        bias_tol=80 * MG,  # zero-g X/Y ±80 mg (Z ±150 mg; one value for all axes here)
        bias_tempco_tol=0.5 * MG,  # ±35 mg over 0–70 °C
        bias_instability=100 * UG,  # assumed
        bias_tau_s=100.0,
        rate_random_walk=1e-4,  # assumed (m/s²/√s)
        max_rate_hz=1000.0,
    )
    gyr = TriadSpec(
        name="gyr",
        unit="rad/s",
        lsb=_gyr_lsb(gyr_range_dps),
        count_min=-32768,
        count_max=32767,
        noise_density=0.005 * DEG,  # datasheet: 0.005 °/s/√Hz
        noise_rms=0.0,
        scale_tol=0.03,  # ±3 %
        cross_axis_tol=0.02,
        bias_tol=20.0 * DEG,  # initial ZRO tolerance ±20 °/s
        bias_tempco_tol=20.0 / 125.0 * DEG,  # ±20 °/s over −40…85 °C
        bias_instability=15.0 / 3600 * DEG,  # assumed: ~15 °/h
        bias_tau_s=100.0,
        rate_random_walk=5e-5 * DEG,  # assumed (rad/s/√s)
        max_rate_hz=8000.0,
    )
    mag = TriadSpec(
        name="mag",
        unit="uT",
        lsb=0.3,  # 0.3 µT/LSB
        count_min=-4096,
        count_max=4095,  # 13-bit, ±1200 µT
        noise_density=0.0,
        noise_rms=0.5,  # assumed (~1.7 LSB)
        scale_tol=0.05,  # assumed
        cross_axis_tol=0.02,  # assumed
        bias_tol=3.0,  # assumed (µT)
        bias_tempco_tol=0.0,
        bias_instability=0.0,
        bias_tau_s=100.0,
        rate_random_walk=0.0,
        max_rate_hz=100.0,
    )
    return Part(
        name="mpu9150",
        description=f"MPU-9150 (±{acc_range_g} g, ±{gyr_range_dps} °/s, AK8975 ±1200 µT), EasyIMP node §3.4.1",
        acc=acc,
        gyr=gyr,
        mag=mag,
        temp_lsb_per_c=340.0,
        temp_offset_c=35.0,
        default_rate_hz=100.0,
        default_mag_rate_hz=100.0,
    )


#: Part constructors by name; names match imocap.core.hub.parts (the hub decoder's scale table).
PARTS = {"icm20602_mmc3416": icm20602_mmc3416, "mpu9150": mpu9150}
_ALIASES = {"icm20602": "icm20602_mmc3416", "icm20602mmc3416": "icm20602_mmc3416", "bionic": "icm20602_mmc3416"}


def get_part(part: str | Part, acc_range_g: int | None = None, gyr_range_dps: int | None = None) -> Part:
    """A Part by name ('icm20602' = 'icm20602_mmc3416', 'mpu9150'), optionally with other full-scale ranges.

    A Part passes through (re-made with the given ranges if any). ValueError names the known parts.
    """
    if isinstance(part, Part):
        if acc_range_g is None and gyr_range_dps is None:
            return part
        fresh = get_part(part.name, acc_range_g, gyr_range_dps)
        return replace(part, acc=fresh.acc, gyr=fresh.gyr, description=fresh.description)
    key = str(part).lower().replace("-", "").replace("+", "")
    key = _ALIASES.get(key.replace("_", ""), key)
    if key not in PARTS:
        raise ValueError(f"unknown sensor part '{part}' (known: icm20602 (= icm20602_mmc3416), mpu9150)")
    kwargs = {}
    if acc_range_g is not None:
        kwargs["acc_range_g"] = int(acc_range_g)
    if gyr_range_dps is not None:
        kwargs["gyr_range_dps"] = int(gyr_range_dps)
    return PARTS[key](**kwargs)
