"""The IMU recording file format (npz), read and written by every offline tool.

A recording holds S sensors sampled together at T instants. Required arrays:

| key | dtype, shape | unit | meaning |
|---|---|---|---|
| ``t_ns`` | int64 [T] | ns | hub time of each sample |
| ``sensors`` | str [S] | — | sensor names (e.g. ``left_wrist``) |
| ``acc`` | float64 [T, S, 3] | m/s² | specific force in the sensor frame (+9.81 up at rest) |
| ``gyr`` | float64 [T, S, 3] | rad/s | angular rate in the sensor frame |
| ``mag`` | float64 [T, S, 3] | µT | magnetic field in the sensor frame; NaN where absent |
| ``rate_hz`` | float64 [] | Hz | nominal sample rate |

Optional arrays (ground truth and metadata, present where known):

| key | dtype, shape | meaning |
|---|---|---|
| ``q_world_from_sensor`` | float64 [T, S, 4] | true sensor orientation, ENU world, [w, x, y, z] |
| ``temp`` | float64 [T, S] | °C |
| any other ``truth_*`` / ``meta_*`` key | any | extra ground truth (segment orientations, joint rotations) |

``meta_json`` (str []) carries free-form JSON metadata (motion name, seed, error models).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

FORMAT_VERSION = 1

_REQUIRED = ("t_ns", "sensors", "acc", "gyr", "mag", "rate_hz")


def load_npz(path: Path, what: str, error: type[Exception]):
    """``np.load`` of an npz archive (no pickles), or ``error`` saying that ``path`` is not a ``what`` file."""
    import zipfile

    if not zipfile.is_zipfile(path):
        raise error(f"{what}: {path} is not a {what} file (not an npz archive; was it written by imocap?)")
    try:
        return np.load(path, allow_pickle=False)
    except Exception as e:  # noqa: BLE001 - any unreadable file gets the same clear message
        raise error(f"{what}: {path} is not a readable npz archive ({type(e).__name__})") from e


class RecordingError(ValueError):
    """A recording file is missing arrays or has inconsistent shapes; the message says which."""


@dataclass
class Recording:
    """S sensors sampled at T instants; see the module docstring for keys, shapes and units."""

    t_ns: np.ndarray
    sensors: list[str]
    acc: np.ndarray
    gyr: np.ndarray
    mag: np.ndarray
    rate_hz: float
    q_world_from_sensor: np.ndarray | None = None
    temp: np.ndarray | None = None
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.t_ns = np.asarray(self.t_ns, dtype=np.int64)
        self.sensors = [str(s) for s in self.sensors]
        for name in ("acc", "gyr", "mag"):
            setattr(self, name, np.asarray(getattr(self, name), dtype=float))
        self.rate_hz = float(self.rate_hz)
        self.validate()

    @property
    def n_samples(self) -> int:
        return int(self.t_ns.shape[0])

    @property
    def duration_s(self) -> float:
        return float(self.t_ns[-1] - self.t_ns[0]) * 1e-9 if self.n_samples else 0.0

    def validate(self) -> None:
        """Raise RecordingError naming the first inconsistent array."""
        T, S = self.t_ns.shape[0], len(self.sensors)
        for name in ("acc", "gyr", "mag"):
            a = getattr(self, name)
            if a.shape != (T, S, 3):
                raise RecordingError(f"recording: '{name}' has shape {a.shape}, expected {(T, S, 3)} (T, S, 3)")
        if self.q_world_from_sensor is not None and np.shape(self.q_world_from_sensor) != (T, S, 4):
            raise RecordingError(
                f"recording: 'q_world_from_sensor' has shape {np.shape(self.q_world_from_sensor)}, expected {(T, S, 4)}"
            )
        if self.temp is not None and np.shape(self.temp) != (T, S):
            raise RecordingError(f"recording: 'temp' has shape {np.shape(self.temp)}, expected {(T, S)}")
        if T > 1 and np.any(np.diff(self.t_ns) <= 0):
            raise RecordingError("recording: 't_ns' must increase strictly")
        if self.rate_hz <= 0:
            raise RecordingError(f"recording: 'rate_hz' must be positive, got {self.rate_hz}")

    def save(self, path: str | Path) -> Path:
        """Write a compressed npz; returns the path written."""
        path = Path(path)
        arrays = {
            "format_version": np.int64(FORMAT_VERSION),
            "t_ns": self.t_ns,
            "sensors": np.array(self.sensors),
            "acc": self.acc,
            "gyr": self.gyr,
            "mag": self.mag,
            "rate_hz": np.float64(self.rate_hz),
            "meta_json": np.array(json.dumps(self.meta)),
        }
        if self.q_world_from_sensor is not None:
            arrays["q_world_from_sensor"] = np.asarray(self.q_world_from_sensor, dtype=float)
        if self.temp is not None:
            arrays["temp"] = np.asarray(self.temp, dtype=float)
        for k, v in self.extras.items():
            arrays[k if k.startswith(("truth_", "meta_")) else f"truth_{k}"] = np.asarray(v)
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "wb") as f:
            np.savez_compressed(f, **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> Recording:
        """Read a recording written by :meth:`save` (or any npz with the required keys)."""
        path = Path(path)
        if not path.exists():
            raise RecordingError(f"recording: no file at {path}")
        data = load_npz(path, "recording", RecordingError)
        with data:
            missing = [k for k in _REQUIRED if k not in data.files]
            if missing:
                raise RecordingError(f"recording: {path} lacks {', '.join(missing)} (required: {', '.join(_REQUIRED)})")
            extras = {k: data[k] for k in data.files if k.startswith(("truth_", "meta_")) and k != "meta_json"}
            meta = json.loads(str(data["meta_json"])) if "meta_json" in data.files else {}
            return cls(
                t_ns=data["t_ns"],
                sensors=list(data["sensors"]),
                acc=data["acc"],
                gyr=data["gyr"],
                mag=data["mag"],
                rate_hz=float(data["rate_hz"]),
                q_world_from_sensor=data["q_world_from_sensor"] if "q_world_from_sensor" in data.files else None,
                temp=data["temp"] if "temp" in data.files else None,
                extras=extras,
                meta=meta,
            )
