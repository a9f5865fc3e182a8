"""Per-triad calibration model (thesis eq. 3.1–3.3, 4.1–4.3) and its JSON file format.

A sensor triad (accelerometer, gyroscope or magnetometer) reads ``y = S·x + b + n``: S [3, 3]
combines scale, misalignment and non-orthogonality (and soft iron for the magnetometer), b [3]
is the bias (hard iron), in the triad's unit (m/s², rad/s, µT). Calibration inverts it:
``x = S⁻¹ (y − b)``.

File format (JSON, ``version`` 1)::

    {"version": 1,
     "sensors": {
       "left_wrist": {"acc": {"S": [[1,0,0],[0,1,0],[0,0,1]], "b": [0,0,0]},
                      "gyr": {...}, "mag": {...}},
       ...}}

Triads or sensors that are absent are identity. Optional per-triad ``"sigma"`` [3] gives the
1-σ uncertainty of calibrated readings (ch. 3 writes it; consumers may ignore it).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

TRIADS = ("acc", "gyr", "mag")


class CalibrationError(ValueError):
    """A calibration file is unreadable or malformed; the message says where."""


@dataclass(frozen=True)
class TriadCalibration:
    """S [3, 3] (dimensionless) and b [3] (triad unit) of ``y = S x + b``; sigma [3] optional."""

    S: np.ndarray = field(default_factory=lambda: np.eye(3))
    b: np.ndarray = field(default_factory=lambda: np.zeros(3))
    sigma: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "S", np.asarray(self.S, dtype=float).reshape(3, 3))
        object.__setattr__(self, "b", np.asarray(self.b, dtype=float).reshape(3))
        if abs(np.linalg.det(self.S)) < 1e-9:
            raise CalibrationError("calibration: S is singular (det ≈ 0); a triad's S must be invertible")

    def apply(self, y: np.ndarray) -> np.ndarray:
        """Calibrated readings x = S⁻¹(y − b). y: [..., 3] raw in SI → [..., 3]."""
        return np.linalg.solve(self.S, (np.asarray(y, dtype=float) - self.b)[..., None])[..., 0]

    def distort(self, x: np.ndarray) -> np.ndarray:
        """The forward model y = S x + b (no noise). x: [..., 3] → [..., 3]."""
        return np.asarray(x, dtype=float) @ self.S.T + self.b

    def to_json(self) -> dict:
        d = {"S": self.S.tolist(), "b": self.b.tolist()}
        if self.sigma is not None:
            d["sigma"] = np.asarray(self.sigma, dtype=float).tolist()
        return d

    @classmethod
    def from_json(cls, d: dict, where: str = "") -> TriadCalibration:
        try:
            return cls(S=d.get("S", np.eye(3)), b=d.get("b", np.zeros(3)), sigma=d.get("sigma"))
        except (ValueError, TypeError) as e:
            raise CalibrationError(f"calibration: {where} needs 'S' as 3×3 and 'b' as 3 numbers ({e})") from e


IDENTITY = TriadCalibration()


@dataclass
class SensorCalibration:
    """The three triads of one sensor; absent ones are identity."""

    acc: TriadCalibration = IDENTITY
    gyr: TriadCalibration = IDENTITY
    mag: TriadCalibration = IDENTITY

    def apply(self, acc: np.ndarray, gyr: np.ndarray, mag: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Calibrate raw SI readings of one sensor, each [..., 3]."""
        return self.acc.apply(acc), self.gyr.apply(gyr), self.mag.apply(mag)


def load_calibration(path: str | Path) -> dict[str, SensorCalibration]:
    """Read a calibration file into {sensor name: SensorCalibration}."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError as e:
        raise CalibrationError(f"calibration: no file at {path}") from e
    except json.JSONDecodeError as e:
        raise CalibrationError(f"calibration: {path} is not valid JSON ({e})") from e
    if doc.get("version") != 1 or not isinstance(doc.get("sensors"), dict):
        raise CalibrationError(f'calibration: {path} must have "version": 1 and a "sensors" object')
    out = {}
    for name, triads in doc["sensors"].items():
        unknown = set(triads) - set(TRIADS)
        if unknown:
            raise CalibrationError(f"calibration: {path} sensor '{name}' has unknown triads {sorted(unknown)}")
        out[name] = SensorCalibration(
            **{t: TriadCalibration.from_json(triads[t], f"{path} {name}.{t}") for t in TRIADS if t in triads}
        )
    return out


def save_calibration(path: str | Path, calibrations: dict[str, SensorCalibration]) -> Path:
    """Write {sensor name: SensorCalibration} in the file format above."""
    path = Path(path)
    doc = {
        "version": 1,
        "sensors": {
            name: {t: getattr(c, t).to_json() for t in TRIADS if getattr(c, t) is not IDENTITY}
            for name, c in calibrations.items()
        },
    }
    path.write_text(json.dumps(doc, indent=2))
    return path
