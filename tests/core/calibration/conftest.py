"""Board recordings shared by the calibration tests (simulated once per session; 3 sensors keep them fast)."""

from __future__ import annotations

import pytest

from imocap.core.calibration.board_motion import ProtocolConfig
from imocap.core.calibration.board_sim import NOISELESS, simulate_board
from imocap.core.calibration.segmentation import segment


@pytest.fixture(scope="session")
def noisy_board():
    rec = simulate_board(3, seed=11, config=ProtocolConfig.quick())
    return rec, segment(rec.acc, rec.gyr, rec.mag, rec.rate_hz)


@pytest.fixture(scope="session")
def clean_board():
    """Noiseless; the user stops 0–40° past the last full turn (sub-sample turn ends)."""
    rec = simulate_board(3, seed=12, errors=NOISELESS, config=ProtocolConfig.quick())
    return rec, segment(rec.acc, rec.gyr, rec.mag, rec.rate_hz)
