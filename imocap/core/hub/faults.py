"""Fault injection on a stream of encoded frames: bit flips, dropped bytes, garbage bursts, truncation.

The virtual hub uses it to exercise the ingest; the decoder's fuzz tests use it to build corrupted
streams whose intact frames are known. Each fault hits whole frames independently with its rate.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class FaultRates:
    """Probability per frame of each fault (0 disables it)."""

    flip: float = 0.0  # one random bit of the frame flips
    drop: float = 0.0  # one random byte of the frame is lost
    garbage: float = 0.0  # a burst of 1–garbage_max random bytes is inserted before the frame
    truncate: float = 0.0  # the frame is cut short at a random length
    garbage_max: int = 64

    @property
    def any(self) -> bool:
        return bool(self.flip or self.drop or self.garbage or self.truncate)


@dataclass
class FaultLog:
    """What was injected; ``damaged`` frames are those a decoder cannot recover."""

    frames: int = 0
    damaged: int = 0
    flips: int = 0
    drops: int = 0
    truncations: int = 0
    garbage_bursts: int = 0
    garbage_bytes: int = 0

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


def corrupt(
    stream: bytes, offsets: np.ndarray, rates: FaultRates, rng: np.random.Generator, log: FaultLog | None = None
) -> tuple[bytes, np.ndarray]:
    """Apply ``rates`` to the frames of ``stream`` (frame i is ``stream[offsets[i]:offsets[i+1]]``).

    Returns the corrupted bytes and ``intact`` [F] bool (frames left untouched).
    """
    offsets = np.asarray(offsets, dtype=np.int64)
    F = offsets.shape[0] - 1
    intact = np.ones(F, bool)
    log = log if log is not None else FaultLog()
    log.frames += F
    if not rates.any or F <= 0:
        return bytes(stream), intact
    u = rng.random((F, 4))
    out = bytearray()
    mv = memoryview(stream)
    for i in range(F):
        frame = bytearray(mv[offsets[i] : offsets[i + 1]])
        if u[i, 2] < rates.garbage:
            n = int(rng.integers(1, rates.garbage_max + 1))
            out += rng.integers(0, 256, n, dtype=np.uint8).tobytes()
            log.garbage_bursts += 1
            log.garbage_bytes += n
        damaged = False
        if u[i, 0] < rates.flip and frame:
            bit = int(rng.integers(0, 8 * len(frame)))
            frame[bit // 8] ^= 1 << (bit % 8)
            log.flips += 1
            damaged = True
        if u[i, 1] < rates.drop and frame:
            del frame[int(rng.integers(0, len(frame)))]
            log.drops += 1
            damaged = True
        if u[i, 3] < rates.truncate and len(frame) > 1:
            del frame[int(rng.integers(1, len(frame))) :]
            log.truncations += 1
            damaged = True
        if damaged:
            intact[i] = False
            log.damaged += 1
        out += frame
    return bytes(out), intact
