"""Simulated recordings of N sensors on one rigid calibration board (thesis §3.6.1, §3.7.7).

Each sensor has its own mounting rotation on the board (a random multiple of 90° about the board axes times
a small random misalignment) and its own random true parameters, drawn as the body-worn simulator draws
them (:func:`imocap.core.sim.errors.draw_triad_truth`: ``y = S x + b + n``, S with scale, misalignment,
non-orthogonality and the node's soft iron, b with the hard iron). The truth depends only on
(seed, n_sensors, part, errors): the calibration protocol, the icosahedron and the test set of one seed
share it, and differ in their motion and noise.

The sensors sit at the board's centre (no lever arm); the field is the homogeneous Earth field.
"""

from __future__ import annotations

import numpy as np

from imocap import __version__
from imocap.core import rotations as rot
from imocap.core.calibration import board_motion as bm
from imocap.core.calibration.triad import SensorCalibration, TriadCalibration
from imocap.core.recording import Recording
from imocap.core.sim import errors as err
from imocap.core.sim.magnetic import EarthField
from imocap.core.sim.parts import get_part
from imocap.core.sim.pipeline import mag_sample_mask

TRIADS = ("acc", "gyr", "mag")
PROTOCOLS = ("board", "icosahedron", "test")
STEPS = ("turns", "fall", "positions")

#: Board-protocol errors: the datasheet model without temperature excursions or clock errors (a calibration is
#: a 2–3 minute session at one temperature, and the board's samples are stamped by one clock).
DEFAULT_ERRORS = err.ErrorConfig().but(temperature=False, timing=False)
#: Noiseless: true S and b, nothing else (continuous values), for exactness tests.
NOISELESS = err.ErrorConfig.none().but(calibration=True, sensor_iron=True)


def mounting_rotations(n_sensors: int, seed: int, misalignment_deg: float = 2.0) -> np.ndarray:
    """[N, 4] q_board_from_sensor: a random 90°-multiple orientation times a 1-σ misalignment_deg rotation."""
    rng = err.stream(seed, "calibration_board/mounting")
    out = np.empty((n_sensors, 4))
    for s in range(n_sensors):
        quarter = rot.from_rotvec(np.pi / 2 * rng.integers(0, 4, 3) * np.eye(3)[rng.permutation(3)[0]])
        flip = rot.from_rotvec(np.pi / 2 * rng.integers(0, 4) * np.eye(3)[rng.integers(0, 3)])
        small = rot.from_rotvec(rng.normal(0, np.deg2rad(misalignment_deg), 3))
        out[s] = rot.normalize(rot.mul(rot.mul(quarter, flip), small))
    return out


def sensor_names(n_sensors: int) -> list[str]:
    return [f"board_{i}" for i in range(n_sensors)]


def _moves(protocol: str, seed: int, cfg: bm.ProtocolConfig, steps: tuple[str, ...]):
    rng = err.stream(seed, f"calibration_board/motion/{protocol}")
    if protocol == "board":
        return bm.board_protocol(rng, cfg, steps)
    if protocol == "icosahedron":
        return bm.icosahedron_protocol(rng)
    if protocol == "test":
        return bm.test_protocol(rng)
    raise ValueError(f"unknown board protocol '{protocol}' (known: {', '.join(PROTOCOLS)})")


def simulate_board(
    n_sensors: int = 7,
    seed: int = 0,
    *,
    protocol: str = "board",
    steps: tuple[str, ...] = STEPS,
    rate_hz: float = 100.0,
    mag_rate_hz: float | None = None,
    part: str = "icm20602",
    errors: err.ErrorConfig = DEFAULT_ERRORS,
    earth: EarthField | None = None,
    config: bm.ProtocolConfig | None = None,
) -> Recording:
    """A board recording of n_sensors sensors (see the module docstring).

    protocol: 'board' (the protocols #1 turns, #2 free falls, #3 positions of §3.6.1, those in ``steps``),
    'icosahedron' (20 positions, for the multi-position baselines) or 'test' (an independent test set);
    rate_hz: acc/gyr sample rate (Hz); mag_rate_hz: magnetometer rate (default rate_hz; NaN between its
    samples, as ``synthesize_recording`` writes); part: sensor part name; errors: which errors (DEFAULT_ERRORS,
    NOISELESS or any ErrorConfig); earth: the field (default
    Kaiserslautern); config: durations and counts of the 'board' protocol.

    Returns a Recording (acc m/s², gyr rad/s, mag µT [T, N, 3]) with ``q_world_from_sensor`` and truth:
    ``truth_S_{acc,gyr,mag}`` [N, 3, 3], ``truth_bias_{acc,gyr,mag}`` [T, N, 3], ``truth_{acc,gyr,mag}_ideal``
    [T, N, 3] (error-free signals), ``truth_q_board_from_sensor`` [N, 4], ``truth_step`` [T] int (index into
    meta['steps'] of the protocol step each sample belongs to) and ``truth_move`` [T] int (0 rest, 1 rotation,
    2 fall); meta['truth_calibration'] is the truth in the calibration file format.
    """
    if n_sensors < 1:
        raise ValueError(f"a board needs at least one sensor, got {n_sensors}")
    if not rate_hz > 0:
        raise ValueError(f"rate_hz must be positive, got {rate_hz}")
    unknown = set(steps) - set(STEPS)
    if unknown:
        raise ValueError(f"unknown protocol steps {sorted(unknown)} (known: {', '.join(STEPS)})")
    spec = get_part(part)
    earth = earth or EarthField()
    cfg = config or bm.ProtocolConfig()
    moves, q_start = _moves(protocol, seed, cfg, tuple(steps))
    kin = bm.sample_moves(moves, q_start, rate_hz)
    q_bs = mounting_rotations(n_sensors, seed)
    q_ws = rot.mul(kin.q_world_from_board[:, None], q_bs[None])  # [T, N, 4]
    ideal = {
        "acc": rot.rotate(rot.conj(q_ws), (kin.acc_world + [0.0, 0.0, bm.GRAVITY])[:, None]),
        "gyr": rot.rotate(rot.conj(q_bs)[None], kin.omega_board[:, None]),
        "mag": rot.rotate(rot.conj(q_ws), earth.vector),
    }
    n = kin.q_world_from_board.shape[0]
    rec_seed = int(err.stream(seed, f"calibration_board/noise/{protocol}").integers(0, 2**31))
    out, extras, calib = {}, {}, {name: {} for name in sensor_names(n_sensors)}
    for triad in TRIADS:
        tspec = spec.triad(triad)
        truth = err.draw_triad_truth(tspec, n_sensors, seed, triad, errors, magnetometer=triad == "mag")
        temp = np.full((n, n_sensors), err.T_REF_C)
        bias = err.bias_trajectory(truth, tspec, temp, 1.0 / rate_hz, rec_seed, triad, errors)
        noise = err.white_noise((n, n_sensors, 3), tspec.noise_sigma(rate_hz), rec_seed, triad, errors)
        y = err.apply_triad(ideal[triad], truth.S, bias, noise)
        out[triad] = tspec.quantise(y) if errors.quantisation else y
        if triad == "mag" and mag_rate_hz is not None:
            out[triad][~mag_sample_mask(n, rate_hz, mag_rate_hz)] = np.nan
        extras[f"truth_S_{triad}"] = truth.S
        extras[f"truth_bias_{triad}"] = bias
        extras[f"truth_{triad}_ideal"] = ideal[triad]
        for s, name in enumerate(sensor_names(n_sensors)):
            calib[name][triad] = TriadCalibration(S=truth.S[s], b=bias[:, s].mean(axis=0)).to_json()
    step_names = sorted({m.step for m in moves})
    extras["truth_q_board_from_sensor"] = q_bs
    extras["truth_step"] = np.repeat([step_names.index(m.step) for m in moves], np.diff(kin.spans, axis=1)[:, 0])
    kinds = {"rest": 0, "rotate": 1, "fall": 2}
    extras["truth_move"] = np.repeat([kinds[m.kind] for m in moves], np.diff(kin.spans, axis=1)[:, 0])
    meta = {
        "generator": "imocap.core.calibration.board_sim.simulate_board",
        "software_version": __version__,
        "seed": int(seed),
        "protocol": protocol,
        "steps": step_names,
        "part": spec.to_json(),
        "errors": errors.to_json(),
        "earth_field_ut": float(earth.intensity_ut),
        "truth_calibration": {"version": 1, "sensors": calib},
    }
    return Recording(
        t_ns=np.rint(np.arange(n) / rate_hz * 1e9).astype(np.int64),
        sensors=sensor_names(n_sensors),
        acc=out["acc"],
        gyr=out["gyr"],
        mag=out["mag"],
        rate_hz=rate_hz,
        q_world_from_sensor=q_ws,
        extras=extras,
        meta=meta,
    )


def truth_calibration(rec: Recording) -> dict[str, SensorCalibration]:
    """The true calibration of a simulated board recording: S and the time-mean of b per sensor and triad."""
    out = {}
    for s, name in enumerate(rec.sensors):
        out[name] = SensorCalibration(
            **{
                t: TriadCalibration(S=rec.extras[f"truth_S_{t}"][s], b=rec.extras[f"truth_bias_{t}"][:, s].mean(axis=0))
                for t in TRIADS
            }
        )
    return out
