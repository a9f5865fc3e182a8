"""Per-sample status flags of the fusion filters, one bitmask (uint16) per sensor and sample.

Every filter output row carries these bits so that downstream consumers (anatomy, pose,
dashboards) can tell how a sample's orientation was obtained and whether its input was sane.
A flag never stops the filter: the output stays a unit quaternion with a covariance that
grows while a reference is missing.
"""

from __future__ import annotations

from enum import IntFlag

import numpy as np


class Flag(IntFlag):
    """Bits of the ``flags`` output ([T, S] uint16)."""

    #: Node-side detector: gyroscope and accelerometer steady for ``qs_min_s``; the gyro bias may update.
    QUASI_STATIC = 1 << 0
    #: The accelerometer was not used at full weight (adaptive covariance above its floor, eq. 4.12/4.13).
    ACC_DISTURBED = 1 << 1
    #: The field was rejected by the norm/dip gate or its covariance (eq. 4.20/4.21) exceeded twice its floor.
    MAG_DISTURBED = 1 << 2
    #: Heading came from the gyroscope alone this sample (magnetometer rejected, invalid or absent).
    HEADING_GYRO_ONLY = 1 << 3
    #: Gyroscope sample non-finite or saturated; the last valid rate was held.
    GYR_INVALID = 1 << 4
    #: Accelerometer sample non-finite, saturated or near zero norm; not used.
    ACC_INVALID = 1 << 5
    #: Magnetometer sample non-finite, saturated or near zero norm (or absent); not used.
    MAG_INVALID = 1 << 6
    #: Time stamp not after the previous one; the sample was ignored (state unchanged).
    TIME_BACKWARDS = 1 << 7
    #: Gap before this sample longer than ``gap_factor`` nominal periods; covariance inflated.
    TIME_GAP = 1 << 8
    #: Sample period differs from the nominal one by more than ``rate_tolerance`` (not a gap).
    RATE_CHANGE = 1 << 9
    #: Filter still converging from its initial state (residuals not yet below ``converge_sigma``).
    CONVERGING = 1 << 10
    #: A new magnetic reference field was accepted after a long disturbance (heading kept continuous).
    MAG_REF_RESET = 1 << 11


#: Input problems (any of these means the sample's raw data was not fully usable).
BAD_INPUT = (
    Flag.GYR_INVALID | Flag.ACC_INVALID | Flag.MAG_INVALID | Flag.TIME_BACKWARDS | Flag.TIME_GAP | Flag.RATE_CHANGE
)


#: What a correction says of the filter's state; in throughput mode (correction_window.py) these are
#: repeated on the samples of a window until its correction.
STATE = Flag.QUASI_STATIC | Flag.ACC_DISTURBED | Flag.MAG_DISTURBED | Flag.HEADING_GYRO_ONLY | Flag.CONVERGING


def describe(bits: int) -> list[str]:
    """Names of the flags set in ``bits`` (an int or numpy integer), e.g. ``['QUASI_STATIC']``."""
    return [f.name for f in Flag if int(bits) & int(f)]


def fraction_set(flags: np.ndarray, flag: Flag) -> float:
    """Fraction of samples in ``flags`` (any shape, integer) that have ``flag`` set."""
    flags = np.asarray(flags)
    return float(np.mean((flags & int(flag)) != 0)) if flags.size else 0.0
