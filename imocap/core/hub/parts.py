"""Sensor part models: datasheet scale factors between raw int16 counts and SI units.

Thesis §3.4: EasyIMP nodes carry an InvenSense MPU-9150 (accelerometer, gyroscope and the AK8975
magnetometer inside); BIONIC nodes an ICM-20602 (accelerometer, gyroscope) with a MEMSIC
MMC3416xPJ magnetometer. Full-scale ranges are the part's register settings; the defaults are the
widest (±16 g, ±2000 °/s), as body motion at 1 kHz needs them.

- accelerometer (both parts): 16384 / 8192 / 4096 / 2048 LSB/g at ±2 / 4 / 8 / 16 g;
- gyroscope (both parts): 131 / 65.5 / 32.8 / 16.4 LSB/(°/s) at ±250 / 500 / 1000 / 2000 °/s;
- magnetometer: MPU-9150's AK8975 0.3 µT/LSB (13 bit, ±4095 counts); MMC3416xPJ 2048 counts/G
  = 0.048828125 µT/LSB (16 bit, ±16 G, the hub removes the 32768 offset);
- temperature: MPU-9150 340 LSB/°C with 35 °C at 0; ICM-20602 326.8 LSB/°C with 25 °C at 0.

Counts are saturated at the int16 limits (and flagged) when SI values exceed the range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

G = 9.80665  # m/s² per g, the datasheets' g
INT16_MIN, INT16_MAX = -32768, 32767

_ACC_LSB_PER_G = {2: 16384.0, 4: 8192.0, 8: 4096.0, 16: 2048.0}
_GYR_LSB_PER_DPS = {250: 131.0, 500: 65.5, 1000: 32.8, 2000: 16.4}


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

    def counts(self, acc: np.ndarray, gyr: np.ndarray, mag: np.ndarray, temp: np.ndarray | None = None):
        """SI → saturated int16 counts: (acc, gyr, mag, temp, saturated flags [..., 3] per triad)."""
        out = []
        sat = []
        for x, lsb in ((acc, self.acc_lsb), (gyr, self.gyr_lsb), (mag, self.mag_lsb)):
            c = np.rint(np.nan_to_num(np.asarray(x, dtype=float) / lsb))
            sat.append(np.any((c > INT16_MAX) | (c < INT16_MIN), axis=-1))
            out.append(np.clip(c, INT16_MIN, INT16_MAX).astype(np.int16))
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


def _make(name: str, mag_lsb: float, temp_lsb_per_c: float, temp_offset: float, acc_g: int, gyr_dps: int):
    if acc_g not in _ACC_LSB_PER_G:
        raise PartError(f"{name}: accelerometer range ±{acc_g} g is not a setting (use {sorted(_ACC_LSB_PER_G)})")
    if gyr_dps not in _GYR_LSB_PER_DPS:
        raise PartError(f"{name}: gyroscope range ±{gyr_dps} °/s is not a setting (use {sorted(_GYR_LSB_PER_DPS)})")
    return PartModel(
        name=name,
        acc_lsb=G / _ACC_LSB_PER_G[acc_g],
        gyr_lsb=math.radians(1.0) / _GYR_LSB_PER_DPS[gyr_dps],
        mag_lsb=mag_lsb,
        temp_lsb=1.0 / temp_lsb_per_c,
        temp_offset=temp_offset,
        acc_range_g=acc_g,
        gyr_range_dps=gyr_dps,
    )


#: name → (mag µT/LSB, temp LSB/°C, temp offset °C)
PART_TABLE = {
    "mpu9150": (0.3, 340.0, 35.0),
    "icm20602_mmc3416": (100.0 / 2048.0, 326.8, 25.0),
}
ALIASES = {"mpu-9150": "mpu9150", "icm20602+mmc3416": "icm20602_mmc3416", "bionic": "icm20602_mmc3416"}
DEFAULT_PART = "icm20602_mmc3416"


def part_model(name: str = DEFAULT_PART, acc_range_g: int = 16, gyr_range_dps: int = 2000) -> PartModel:
    """The PartModel for a part name (``mpu9150``, ``icm20602_mmc3416``) and range settings."""
    key = ALIASES.get(str(name).lower(), str(name).lower())
    if key not in PART_TABLE:
        raise PartError(f"unknown part model {name!r}; known: {', '.join(PART_TABLE)}")
    mag_lsb, temp_lsb, temp_off = PART_TABLE[key]
    return _make(key, mag_lsb, temp_lsb, temp_off, int(acc_range_g), int(gyr_range_dps))
