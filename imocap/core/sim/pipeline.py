"""Motion → synthetic six-sensor MIMU recording with every ground truth (thesis eq. 3.1–3.3, §4.6).

Steps: resolve the motion (a Motion, a procedural name, or a mocap file) → continuous trajectories
(:mod:`trajectory`) at the true sampling instants → ideal signals (:mod:`kinematic_signals`) and the
local magnetic field (:mod:`magnetic`) → sensor errors (:mod:`errors`) and the part's quantisation
and saturation (:mod:`parts`) → a :class:`imocap.core.recording.Recording`.

Truth recorded (``Recording.extras``, saved as ``truth_*``):

| key | shape | meaning |
|---|---|---|
| q_world_from_sensor (field) | [T, S, 4] | true sensor orientation, ENU |
| truth_q_world_from_segment | [T, S, 4] | orientation of the segment carrying each sensor, ENU |
| truth_pos_world | [T, S, 3] m | sensor positions, ENU (floor z = 0) |
| truth_field_world | [T, S, 3] µT | local magnetic field at each sensor, ENU |
| truth_joint_rotvec | [T, 24, 3] rad, float32 | interpolated SMPL-frame parent-relative joint rotations |
| truth_root_pos | [T, 3] m | pelvis position, SMPL world frame |
| truth_offsets | [24, 3] m | the motion's rest offsets |
| truth_q_world_from_smpl | [4] | ENU-from-SMPL rotation used (includes the heading) |
| truth_t_true_ns | [T] int64 | true sampling instants (t_ns carries the clock error and jitter) |
| truth_temp | [T, S] °C | true node temperature (``temp`` holds the sensor's reading) |
| truth_S_{acc,gyr,mag} | [S, 3, 3] | sensitivity matrices of ``y = S x + b`` |
| truth_bias_{acc,gyr,mag} | [T, S, 3] | bias trajectories b(t) (m/s², rad/s, µT) |
| truth_gyr_switch_on_bias | [S, 3] rad/s | switch-on part of truth_bias_gyr (``gyr_switch_on_max`` > 0) |
| truth_{acc,gyr,mag}_ideal | [T, S, 3] | error-free signals (only with ``ideal_signals=True``) |

``meta["truth_calibration"]`` holds S and the time-mean of b per sensor and triad in the calibration file
format of :mod:`imocap.core.calibration.triad` (what a calibration from this recording should find).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np

from imocap.core.body.motion import Motion
from imocap.core.body.sites import DEFAULT_SITES, SensorSite
from imocap.core.calibration.triad import TriadCalibration
from imocap.core.recording import Recording
from imocap.core.sim import errors as err
from imocap.core.sim.kinematic_signals import GRAVITY, body_rate, field_in_sensor, specific_force
from imocap.core.sim.magnetic import ApproachEvent, EarthField, MagneticEnvironment, make_environment
from imocap.core.sim.parts import Part, get_part
from imocap.core.sim.trajectory import MotionTrajectory

TRIADS = ("acc", "gyr", "mag")


class SynthError(ValueError):
    """Synthesis parameters that cannot work; the message says what to change."""


def resolve_motion(
    motion: str | Path | Motion,
    seconds: float | None,
    motion_rate_hz: float = 60.0,
    seed: int = 0,
    height_m: float | None = None,
) -> Motion:
    """A Motion from a Motion (as is), a procedural name (imocap.core.motion) or a mocap file (imocap.core.mocap).

    A name or file gets a little more than ``seconds`` so the last output sample lies inside the motion.
    """
    if isinstance(motion, Motion):
        if height_m is not None:
            raise SynthError("height_m applies to a named or file motion; a Motion object already has its offsets")
        return motion
    from imocap.core.sources import MotionSourceError, load_motion_source

    margin = None if seconds is None else seconds + 2.0 / motion_rate_hz + 1e-6
    try:
        return load_motion_source(motion, seconds=margin, rate_hz=motion_rate_hz, seed=seed, height_m=height_m)
    except (MotionSourceError, ImportError, AttributeError) as e:
        raise SynthError(f"cannot load motion '{motion}': {e}") from e


def mag_sample_mask(n: int, rate_hz: float, mag_rate_hz: float) -> np.ndarray:
    """[n] bool: samples at which the magnetometer delivers a new value (the first sample at or after each tick)."""
    if mag_rate_hz > rate_hz * (1 + 1e-9):
        raise SynthError(f"magnetometer rate {mag_rate_hz} Hz exceeds the sample rate {rate_hz} Hz; lower --mag-rate")
    k = np.arange(n)
    tick = np.floor(k * (mag_rate_hz / rate_hz) + 1e-9).astype(np.int64)
    mask = np.ones(n, dtype=bool)
    mask[1:] = tick[1:] != tick[:-1]
    return mask


def synthesize_recording(
    motion: str | Path | Motion,
    seconds: float | None,
    rate_hz: float,
    seed: int = 0,
    part: str | Part = "icm20602",
    errors: bool | err.ErrorConfig = True,
    environment: str | MagneticEnvironment = "homogeneous",
    sites: Sequence[SensorSite] = DEFAULT_SITES,
    height_m: float | None = None,
    mag_rate_hz: float | None = None,
    *,
    motion_rate_hz: float = 60.0,
    heading_deg: float = 0.0,
    earth: EarthField | None = None,
    events: Sequence[ApproachEvent] | None = None,
    gravity: float = GRAVITY,
    acc_range_g: int | None = None,
    gyr_range_dps: int | None = None,
    joint_truth: bool = True,
    ideal_signals: bool = False,
    t0_ns: int = 0,
    progress: Callable[[float], None] | None = None,
) -> Recording:
    """Synthesize S sensors' accelerometer, gyroscope and magnetometer signals of a motion.

    motion: a Motion, a procedural motion name ('walk', …) or a mocap file (.amc/.bvh[.xz]);
    seconds: length (s; None = the whole Motion); rate_hz: acc/gyr sample rate (Hz), independent of
    the motion's frame rate; seed: every random draw (motion, errors, environment); part: 'icm20602'
    (ICM-20602 + MMC3416, §3.4.3) or 'mpu9150', or a Part; errors: True (all), False (ideal signals,
    exact timestamps) or an ErrorConfig; environment: 'homogeneous', 'indoor', 'magnet',
    'indoor+magnet' or a MagneticEnvironment; sites: sensor sites (names and mounting); height_m:
    stature for a named/file motion; mag_rate_hz: magnetometer rate (default: the part's, at most
    rate_hz; samples without a new value are NaN); motion_rate_hz: frame rate a named/file motion is
    made at; heading_deg: rotation of the whole motion about ENU up; earth: Earth field; events:
    approach events of the 'magnet' environment (default: experiment-4 schedule); gravity: m/s²;
    acc_range_g / gyr_range_dps: full-scale ranges (default ±16 g, ±2000 °/s); joint_truth: record
    every joint's rotation; ideal_signals: also record the error-free signals; t0_ns: first timestamp;
    progress: called with the fraction done (0–1).

    Returns a Recording with t_ns [T], acc [T, S, 3] m/s², gyr [T, S, 3] rad/s, mag [T, S, 3] µT (NaN
    between magnetometer samples), q_world_from_sensor [T, S, 4] (ENU), temp [T, S] °C, and the truth
    listed in this module's docstring.
    """
    if not (rate_hz > 0 and np.isfinite(rate_hz)):
        raise SynthError(f"sample rate must be a positive number of Hz, got {rate_hz}")
    if seconds is not None and not seconds > 0:
        raise SynthError(f"seconds must be positive, got {seconds}")
    sites = tuple(sites)
    if not sites:
        raise SynthError("no sensor sites given")
    cfg = err.ErrorConfig.coerce(errors)
    try:
        spec = get_part(part, acc_range_g, gyr_range_dps)
    except ValueError as e:
        raise SynthError(str(e)) from e
    report = progress or (lambda f: None)

    mot = resolve_motion(motion, seconds, motion_rate_hz, seed, height_m)
    if seconds is None:
        seconds = mot.duration_s
    if seconds > mot.duration_s + 1e-9:
        raise SynthError(
            f"motion '{mot.name}' lasts {mot.duration_s:.3f} s; ask for at most that many seconds (got {seconds})"
        )
    n = int(np.floor(seconds * rate_hz + 1e-9))
    if n < 2:
        raise SynthError(f"{seconds} s at {rate_hz} Hz gives fewer than 2 samples")
    n_s = len(sites)
    names = [s.name for s in sites]
    mag_rate = float(mag_rate_hz) if mag_rate_hz is not None else min(spec.default_mag_rate_hz, rate_hz)
    if mag_rate <= 0:
        raise SynthError(f"magnetometer rate must be positive, got {mag_rate}")

    # True sampling instants are the nominal grid; the clock error and jitter go into the stamps.
    t_true, t_clock, clock_ppm = err.sample_times(n, rate_hz, seed, cfg)
    t_ns = int(t0_ns) + np.rint(t_clock * 1e9).astype(np.int64)

    traj = MotionTrajectory(mot, sites, heading_deg)
    kin = traj.kinematics(t_true, joint_truth=joint_truth, progress=lambda f: report(0.6 * f))
    q = kin.q_world_from_sensor
    ideal = {
        "acc": specific_force(kin.acc_world, q, gravity),
        "gyr": body_rate(kin.omega_world, q),
    }
    env = (
        environment
        if isinstance(environment, MagneticEnvironment)
        else _environment(environment, seconds, n_s, seed, earth, events)
    )
    field_world = env.field(kin.pos_world, t_true)
    ideal["mag"] = field_in_sensor(field_world, q)
    report(0.8)

    has_mag = mag_sample_mask(n, rate_hz, mag_rate)
    temp_true = err.temperature_trajectory(t_true, n_s, seed, cfg)
    dt = 1.0 / rate_hz
    out: dict[str, np.ndarray] = {}
    extras: dict[str, np.ndarray] = {}
    calib: dict[str, dict] = {name: {} for name in names}
    for triad in TRIADS:
        tspec = spec.triad(triad)
        truth = err.draw_triad_truth(tspec, n_s, seed, triad, cfg, magnetometer=triad == "mag")
        bias = err.bias_trajectory(truth, tspec, temp_true, dt, seed, triad, cfg)
        if triad == "gyr" and cfg.gyr_switch_on_max > 0:
            extras["truth_gyr_switch_on_bias"] = switch_on = err.switch_on_bias(n_s, seed, cfg)
            bias = bias + switch_on[None]
        sigma = tspec.noise_sigma(mag_rate if triad == "mag" else rate_hz)
        noise = err.white_noise((n, n_s, 3), sigma, seed, triad, cfg)
        y = err.apply_triad(ideal[triad], truth.S, bias, noise)
        if cfg.quantisation:
            y = tspec.quantise(y)
        if triad == "mag":
            y[~has_mag] = np.nan
        out[triad] = y
        extras[f"truth_S_{triad}"] = truth.S
        extras[f"truth_bias_{triad}"] = bias
        if ideal_signals:
            extras[f"truth_{triad}_ideal"] = ideal[triad]
        b_mean = bias.mean(axis=0)
        for s, name in enumerate(names):
            calib[name][triad] = TriadCalibration(S=truth.S[s], b=b_mean[s]).to_json()
    report(0.95)

    if cfg.temperature:
        t_noise = err.stream(seed, "temperature/noise").normal(0.0, cfg.temp_noise_c, temp_true.shape)
        temp_read = spec.quantise_temp(temp_true + t_noise)
    else:
        temp_read = temp_true.copy()

    extras.update(
        truth_q_world_from_segment=kin.q_world_from_segment,
        truth_pos_world=kin.pos_world,
        truth_field_world=field_world,
        truth_root_pos=kin.root_pos,
        truth_offsets=np.asarray(mot.offsets, dtype=float),
        truth_q_world_from_smpl=traj.q_world_from_smpl,
        truth_t_true_ns=int(t0_ns) + np.rint(t_true * 1e9).astype(np.int64),
        truth_temp=temp_true,
    )
    if kin.joint_rotvec is not None:
        extras["truth_joint_rotvec"] = kin.joint_rotvec.astype(np.float32)
    meta = {
        "generator": "imocap.core.sim.synthesize_recording",
        "seed": int(seed),
        "motion": {
            "name": mot.name,
            "source": mot.source,
            "licence": mot.licence,
            "rate_hz": mot.rate_hz,
            "n_frames": mot.n_frames,
        },
        "seconds": float(seconds),
        "mag_rate_hz": mag_rate,
        "heading_deg": float(heading_deg),
        "gravity": float(gravity),
        "part": spec.to_json(),
        "errors": cfg.to_json(),
        "clock_ppm": clock_ppm,
        "environment": env.to_json(),
        "sites": [asdict(s) for s in sites],
        "truth_calibration": {"version": 1, "sensors": calib},
    }
    rec = Recording(
        t_ns=t_ns,
        sensors=names,
        acc=out["acc"],
        gyr=out["gyr"],
        mag=out["mag"],
        rate_hz=rate_hz,
        q_world_from_sensor=q,
        temp=temp_read,
        extras=extras,
        meta=meta,
    )
    report(1.0)
    return rec


def _environment(name, seconds, n_s, seed, earth, events) -> MagneticEnvironment:
    try:
        return make_environment(name, seconds, n_s, seed=seed, earth=earth, events=events)
    except ValueError as e:
        raise SynthError(str(e)) from e


def truth_motion(rec: Recording, rate_hz: float | None = None) -> Motion:
    """The ground-truth Motion of a synthesized recording, at its sample instants (SMPL frame).

    Needs ``joint_truth=True`` at synthesis. rate_hz defaults to the recording's rate.
    """
    if "truth_joint_rotvec" not in rec.extras:
        raise ValueError("recording has no truth_joint_rotvec; synthesize it with joint_truth=True")
    name = rec.meta.get("motion", {}).get("name", "synthesized")
    return Motion(
        name=name,
        rate_hz=rate_hz or rec.rate_hz,
        joint_rotvec=np.asarray(rec.extras["truth_joint_rotvec"], dtype=float),
        root_pos=np.asarray(rec.extras["truth_root_pos"], dtype=float),
        offsets=np.asarray(rec.extras["truth_offsets"], dtype=float),
        source=rec.meta.get("motion", {}).get("source", "synthesized"),
        licence=rec.meta.get("motion", {}).get("licence", ""),
    )
