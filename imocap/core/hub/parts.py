"""Scale between a node's raw counts and SI units, from the part's datasheet (thesis §3.4).

The datasheet numbers live once, in :mod:`imocap.core.sim.parts` (which the simulator also uses):
EasyIMP nodes carry an InvenSense MPU-9150 (its magnetometer is the AK8975: 0.3 µT/LSB, 13 bit),
BIONIC nodes an ICM-20602 with a MEMSIC MMC3416xPJ (2048 counts/G, 16 bit, the hub removes the
32768 offset). Accelerometer 16384/8192/4096/2048 LSB/g at ±2/4/8/16 g and gyroscope
131/65.5/32.8/16.4 LSB/(°/s) at ±250/500/1000/2000 °/s on both; the defaults are the widest ranges,
as body motion at 1 kHz needs them. Temperature: 340 LSB/°C + 35 °C (MPU-9150), 326.8 LSB/°C + 25 °C
(ICM-20602). SI values beyond a triad's output range saturate at its count limits (int16, or the
AK8975's ±4095) and are flagged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

INT16_MIN, INT16_MAX = -32768, 32767
DEFAULT_PART = "icm20602_mmc3416"
_CANONICAL = {
    "icm20602": DEFAULT_PART,
    "icm20602_mmc3416": DEFAULT_PART,
    "bionic": DEFAULT_PART,
    "icm20602+mmc3416": DEFAULT_PART,
    "mpu9150": "mpu9150",
    "mpu-9150": "mpu9150",
}


class PartError(ValueError):
    """An unknown part model or range; the message lists the known ones."""


@dataclass(frozen=True)
class PartModel:
    """Scale of one node's part: SI value = counts × lsb (temperature: counts × temp_lsb + temp_offset)."""

    name: str
    acc_lsb: float  # m/s² per count
    gyr_lsb: float  # rad/s per count
    mag_lsb: float  # µT per count
    temp_lsb: float  # °C per count
    temp_offset: float  # °C at count 0
    acc_range_g: int
    gyr_range_dps: int
    count_limits: tuple[tuple[int, int], tuple[int, int], tuple[int, int]] = ((INT16_MIN, INT16_MAX),) * 3

    def counts(self, acc: np.ndarray, gyr: np.ndarray, mag: np.ndarray, temp: np.ndarray | None = None):
        """SI → saturated int16 counts: (acc, gyr, mag, temp, saturated [..] per triad). NaN → 0."""
        out, sat = [], []
        for x, lsb, (lo, hi) in zip(
            (acc, gyr, mag), (self.acc_lsb, self.gyr_lsb, self.mag_lsb), self.count_limits, strict=True
        ):
            c = np.rint(np.nan_to_num(np.asarray(x, dtype=float) / lsb))
            sat.append(np.any((c > hi) | (c < lo), axis=-1))
            out.append(np.clip(c, lo, hi).astype(np.int16))
        if temp is None:
            t = np.zeros(out[0].shape[:-1], np.int16)
        else:
            tc = np.rint(np.nan_to_num((np.asarray(temp, dtype=float) - self.temp_offset) / self.temp_lsb))
            t = np.clip(tc, INT16_MIN, INT16_MAX).astype(np.int16)
        return out[0], out[1], out[2], t, sat

    def to_si(self, acc_counts, gyr_counts, mag_counts, temp_counts=None):
        """Counts → SI (m/s², rad/s, µT, °C)."""
        acc = np.asarray(acc_counts, dtype=float) * self.acc_lsb
        gyr = np.asarray(gyr_counts, dtype=float) * self.gyr_lsb
        mag = np.asarray(mag_counts, dtype=float) * self.mag_lsb
        temp = None if temp_counts is None else np.asarray(temp_counts, dtype=float) * self.temp_lsb + self.temp_offset
        return acc, gyr, mag, temp


def part_model(name: str = DEFAULT_PART, acc_range_g: int = 16, gyr_range_dps: int = 2000) -> PartModel:
    """The PartModel for a part name (``icm20602_mmc3416``, ``mpu9150``) and its range settings."""
    from imocap.core.sim.parts import get_part

    key = _CANONICAL.get(str(name).lower())
    if key is None:
        raise PartError(f"unknown part model {name!r}; known: icm20602_mmc3416, mpu9150")
    try:
        p = get_part(key, int(acc_range_g), int(gyr_range_dps))
    except ValueError as e:
        raise PartError(f"{key}: {e}") from None
    limits = tuple((t.count_min, t.count_max) for t in (p.acc, p.gyr, p.mag))
    return PartModel(
        key,
        p.acc.lsb,
        p.gyr.lsb,
        p.mag.lsb,
        1.0 / p.temp_lsb_per_c,
        p.temp_offset_c,
        int(acc_range_g),
        int(gyr_range_dps),
        limits,
    )
