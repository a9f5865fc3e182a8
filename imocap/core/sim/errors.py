"""Sensor error models (thesis eq. 3.1–3.3), drawn deterministically from a seed and kept as truth.

Each triad reads ``y(t) = S·x(t) + b(t) + w(t)``, then is quantised to whole LSBs and saturated
(:meth:`imocap.core.sim.parts.TriadSpec.quantise`):

- S = diag(1 + k) · N · R_mis: scale-factor errors k, non-orthogonality N (unit lower-triangular),
  misalignment R_mis (a small rotation of the sensed axes against the package). For the
  magnetometer S also carries the node's own soft iron: S_mag = S_sensor · (I + K_si), K_si symmetric.
- b(t) = b0 + c_T·(T(t) − 25 °C) + b_GM(t) + b_RW(t): turn-on bias b0, temperature coefficient c_T
  times the temperature excursion, first-order Gauss–Markov bias instability and a rate random walk.
  The magnetometer's b also carries the node's hard iron: b_mag = S_sensor·h + b0.
- w: white Gaussian noise, σ = density·√(rate/2) per sample (magnetometers: the part's rms).
- T(t): the node's temperature, a warm-up from switch-on plus a slow random wander (°C).
- timing: the clock that stamps the samples runs ``clock_ppm`` off true time and each stamp has jitter.

Random draws use one independent stream per component (``stream(seed, name)``), so switching one
error off leaves the others unchanged — the error-free and erroneous recordings of a seed differ by
exactly the switched-on errors.
"""

from __future__ import annotations

import zlib
from dataclasses import asdict, dataclass, field, replace

import numpy as np
from scipy.signal import lfilter

from imocap.core import rotations as rot
from imocap.core.sim.parts import TriadSpec

#: Temperature at which the turn-on bias b0 is defined (°C).
T_REF_C = 25.0
#: Allan-deviation peak of a first-order Gauss–Markov process, per unit σ (at averaging time ≈ 1.9 τ).
GM_ALLAN_PEAK = 0.617


def stream(seed: int, name: str, *more: int) -> np.random.Generator:
    """An independent random generator for one error component: the same (seed, name) gives the same draws."""
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, zlib.crc32(name.encode()), *[int(m) for m in more]])


@dataclass(frozen=True)
class ErrorConfig:
    """Which errors to simulate and how large the non-datasheet ones are.

    Switches: calibration (S and b0), white_noise, bias_drift (Gauss–Markov + random walk), temperature
    (warm-up and wander; moves the bias through its temperature coefficient), sensor_iron (the node's
    own soft/hard iron in the magnetometer's S and b), quantisation (whole LSBs + saturation), timing
    (clock offset + timestamp jitter).
    severity: multiplies every random magnitude (1 = datasheet-like; 0.5 a good part, 2 a bad one).
    soft_iron: 1-σ of the node's symmetric soft-iron matrix elements (fraction); hard_iron_ut: 1-σ per
    axis (µT) — assumed for a small PCB with a LiPo cell. clock_ppm: 1-σ sensor-clock rate error (ppm);
    jitter_s: 1-σ timestamp jitter (s), truncated at ±0.3 sample.
    ambient_c, ambient_sd_c: room temperature (°C) and its spread between sensors; warmup_c, warmup_sd_c:
    final rise by self-heating and skin contact (°C); warmup_tau_s: its time constant (s);
    on_before_max_s: the node was switched on up to this long before the recording starts (s);
    wander_c, wander_tau_s: slow Gauss–Markov temperature wander (°C, s); temp_noise_c: temperature
    sensor noise (°C, 1-σ).
    gyr_switch_on_max: largest switch-on gyro bias (rad/s) that the calibration does not know: each
    sensor gets one of random direction and norm uniform in [0, this] (× severity), constant over the
    recording and kept as ``truth_gyr_switch_on_bias``. MEMS gyros shift their zero-rate output at every
    switch-on (a real nine-sensor recording had 0.024–0.034 rad/s on 4 of 9 sensors after the
    factory calibration); 0 (default) leaves every existing recording unchanged.
    """

    calibration: bool = True
    white_noise: bool = True
    bias_drift: bool = True
    temperature: bool = True
    sensor_iron: bool = True
    quantisation: bool = True
    timing: bool = True
    severity: float = 1.0
    soft_iron: float = 0.03
    hard_iron_ut: float = 8.0
    clock_ppm: float = 20.0
    jitter_s: float = 20e-6
    ambient_c: float = 23.0
    ambient_sd_c: float = 1.0
    warmup_c: float = 8.0
    warmup_sd_c: float = 2.0
    warmup_tau_s: float = 300.0
    on_before_max_s: float = 300.0
    wander_c: float = 0.2
    wander_tau_s: float = 120.0
    temp_noise_c: float = 0.05
    gyr_switch_on_max: float = 0.0

    @classmethod
    def none(cls) -> ErrorConfig:
        """Ideal sensors: every switch off (continuous values, exact timestamps)."""
        return cls(
            calibration=False,
            white_noise=False,
            bias_drift=False,
            temperature=False,
            sensor_iron=False,
            quantisation=False,
            timing=False,
        )

    @classmethod
    def coerce(cls, errors: bool | ErrorConfig) -> ErrorConfig:
        """True → all errors, False → none, an ErrorConfig → itself."""
        if isinstance(errors, ErrorConfig):
            return errors
        return cls() if errors else cls.none()

    def but(self, **changes) -> ErrorConfig:
        """A copy with some fields changed: ``ErrorConfig().but(white_noise=False)`` (all errors but white
        noise), ``ErrorConfig.none().but(quantisation=True)`` (ideal but quantised)."""
        return replace(self, **changes)

    def to_json(self) -> dict:
        return asdict(self)


def _clipped_normal(rng: np.random.Generator, tol: float, shape) -> np.ndarray:
    """Draws with σ = tol/3 clipped at ±tol (a datasheet '±tol' read as the 3-σ limit)."""
    return np.clip(rng.normal(0.0, tol / 3.0, shape), -tol, tol)


@dataclass
class TriadTruth:
    """True error parameters of one triad for S sensors (unit of the triad).

    S [S, 3, 3] total sensitivity matrix (``y = S x + b``); scale [S, 3] (k); misalignment_rotvec [S, 3] rad;
    nonorthogonality [S, 3] (N[1,0], N[2,0], N[2,1]); soft_iron [S, 3, 3] (K_si, magnetometer only, else 0);
    hard_iron [S, 3] (h, magnetometer only); b0 [S, 3] bias at 25 °C including S·h; tempco [S, 3] per °C.
    """

    S: np.ndarray
    scale: np.ndarray
    misalignment_rotvec: np.ndarray
    nonorthogonality: np.ndarray
    soft_iron: np.ndarray
    hard_iron: np.ndarray
    b0: np.ndarray
    tempco: np.ndarray
    extra: dict = field(default_factory=dict)


def draw_triad_truth(
    spec: TriadSpec, n_sensors: int, seed: int, triad: str, cfg: ErrorConfig, magnetometer: bool = False
) -> TriadTruth:
    """Draw S, b0 and temperature coefficients of one triad for n_sensors sensors from (seed, triad)."""
    sev = cfg.severity
    rng = stream(seed, f"calibration/{triad}")
    # Draw everything always (fixed stream layout), then zero what is switched off.
    k = _clipped_normal(rng, spec.scale_tol * sev, (n_sensors, 3))
    half = 0.5 * spec.cross_axis_tol * sev
    mis = _clipped_normal(rng, half, (n_sensors, 3))
    nono = _clipped_normal(rng, half, (n_sensors, 3))
    b0 = _clipped_normal(rng, spec.bias_tol * sev, (n_sensors, 3))
    tc = _clipped_normal(rng, spec.bias_tempco_tol * sev, (n_sensors, 3))
    a = rng.normal(0.0, cfg.soft_iron * sev, (n_sensors, 3, 3))
    h = rng.normal(0.0, cfg.hard_iron_ut * sev, (n_sensors, 3))
    if not cfg.calibration:
        k[:], mis[:], nono[:], b0[:] = 0.0, 0.0, 0.0, 0.0
    if not cfg.temperature:
        tc[:] = 0.0
    K_si = 0.5 * (a + np.swapaxes(a, -1, -2)) if (magnetometer and cfg.sensor_iron) else np.zeros((n_sensors, 3, 3))
    h = h if (magnetometer and cfg.sensor_iron) else np.zeros((n_sensors, 3))
    N = np.tile(np.eye(3), (n_sensors, 1, 1))
    N[:, 1, 0], N[:, 2, 0], N[:, 2, 1] = nono[:, 0], nono[:, 1], nono[:, 2]
    S_sensor = (1.0 + k)[:, :, None] * (N @ rot.to_matrix(rot.from_rotvec(mis)))
    S = S_sensor @ (np.eye(3) + K_si)
    b = b0 + np.einsum("sij,sj->si", S_sensor, h)
    return TriadTruth(
        S=S,
        scale=k,
        misalignment_rotvec=mis,
        nonorthogonality=nono,
        soft_iron=K_si,
        hard_iron=h,
        b0=b,
        tempco=tc,
    )


def gauss_markov(n: int, shape: tuple[int, ...], dt_s: float, sigma: float, tau_s: float, rng) -> np.ndarray:
    """Stationary first-order Gauss–Markov process [n, *shape] with std sigma and correlation time tau_s.

    Exact discretisation x_{k+1} = φ x_k + σ√(1−φ²) w_k, φ = exp(−dt/τ), x_0 ~ N(0, σ²); vectorised
    with a linear filter (no Python loop over samples).
    """
    w = rng.standard_normal((n, *shape))
    x0 = rng.standard_normal(shape) * sigma
    if sigma == 0.0 or n == 0:
        return np.zeros((n, *shape))
    phi = float(np.exp(-dt_s / tau_s))
    gain = sigma * np.sqrt(1.0 - phi * phi)
    zi = (phi * x0)[None]
    y, _ = lfilter([gain], [1.0, -phi], w, axis=0, zi=zi)
    return y


def random_walk(n: int, shape: tuple[int, ...], dt_s: float, density: float, rng) -> np.ndarray:
    """Random walk [n, *shape] starting at 0 with increments N(0, density²·dt) (density: unit/√s)."""
    steps = rng.standard_normal((n, *shape)) * (density * np.sqrt(dt_s))
    steps[0] = 0.0
    return np.cumsum(steps, axis=0)


def temperature_trajectory(t_s: np.ndarray, n_sensors: int, seed: int, cfg: ErrorConfig) -> np.ndarray:
    """True node temperature [T, S] °C at times t_s [T] (s): warm-up from switch-on plus slow wander.

    T(t) = T_amb + ΔT·(1 − exp(−(t + t_on)/τ)) + wander(t); with temperature off, T = 25 °C.
    """
    t_s = np.asarray(t_s, dtype=float)
    if not cfg.temperature:
        return np.full((t_s.shape[0], n_sensors), T_REF_C)
    rng = stream(seed, "temperature")
    amb = cfg.ambient_c + rng.normal(0.0, cfg.ambient_sd_c, n_sensors)
    rise = np.maximum(0.0, cfg.warmup_c + rng.normal(0.0, cfg.warmup_sd_c, n_sensors))
    t_on = rng.uniform(0.0, cfg.on_before_max_s, n_sensors)
    tau = cfg.warmup_tau_s * rng.uniform(0.7, 1.3, n_sensors)
    dt = float(np.median(np.diff(t_s))) if t_s.shape[0] > 1 else 1.0
    wander = gauss_markov(t_s.shape[0], (n_sensors,), dt, cfg.wander_c, cfg.wander_tau_s, rng)
    return amb + rise * (1.0 - np.exp(-(t_s[:, None] + t_on) / tau)) + wander


def bias_trajectory(
    truth: TriadTruth,
    spec: TriadSpec,
    temp_c: np.ndarray,
    dt_s: float,
    seed: int,
    triad: str,
    cfg: ErrorConfig,
) -> np.ndarray:
    """True bias b(t) [T, S, 3] (unit): b0 + c_T (T − 25 °C) + Gauss–Markov + random walk."""
    n, n_s = temp_c.shape
    b = truth.b0[None] + truth.tempco[None] * (temp_c - T_REF_C)[..., None]
    if cfg.bias_drift:  # its own stream: skipping it changes no other draw
        rng = stream(seed, f"bias_drift/{triad}")
        sigma = spec.bias_instability / GM_ALLAN_PEAK * cfg.severity
        b = b + gauss_markov(n, (n_s, 3), dt_s, sigma, spec.bias_tau_s, rng)
        b = b + random_walk(n, (n_s, 3), dt_s, spec.rate_random_walk * cfg.severity, rng)
    return b


def switch_on_bias(n_sensors: int, seed: int, cfg: ErrorConfig) -> np.ndarray:
    """[S, 3] rad/s: each sensor's switch-on gyro bias (random direction, norm uniform in [0, max]).

    Zeros when ``cfg.gyr_switch_on_max`` is 0; its own stream, so it changes no other draw."""
    rng = stream(seed, "switch_on/gyr")
    direction = rng.standard_normal((n_sensors, 3))
    norm = rng.uniform(0.0, cfg.gyr_switch_on_max * cfg.severity, n_sensors)
    return direction / np.linalg.norm(direction, axis=-1, keepdims=True) * norm[:, None]


def white_noise(shape: tuple[int, ...], sigma: float, seed: int, triad: str, cfg: ErrorConfig) -> np.ndarray:
    """White Gaussian noise of 1-σ ``sigma`` (unit), or zeros when switched off."""
    if not cfg.white_noise:
        return np.zeros(shape)
    return stream(seed, f"white_noise/{triad}").standard_normal(shape) * (sigma * cfg.severity)


def apply_triad(x: np.ndarray, S: np.ndarray, bias: np.ndarray, noise: np.ndarray) -> np.ndarray:
    """Eq. 3.1–3.3 before quantisation: y = S x + b + w. x, bias, noise [T, S, 3]; S [S, 3, 3]. Returns [T, S, 3]."""
    return np.einsum("sij,tsj->tsi", S, x) + bias + noise


def sample_times(n: int, rate_hz: float, seed: int, cfg: ErrorConfig) -> tuple[np.ndarray, np.ndarray, float]:
    """True sampling instants and the clock's timestamps of n samples.

    Returns (t_true_s [n] s, t_clock_s [n] s, clock_ppm): the sensors sample on the nominal grid
    t_true = k/rate (true time); the node/hub clock that stamps them runs clock_ppm fast and each stamp
    has jitter (1-σ jitter_s, truncated at ±0.3 sample): t_clock = t_true·(1 + ppm·1e-6) + jitter.
    (Which clock is called true is a convention; what matters downstream is that stamp spacing and true
    spacing differ.) Without timing errors t_clock = t_true and ppm = 0.
    """
    t_true = np.arange(n, dtype=float) / rate_hz
    if not cfg.timing:
        return t_true, t_true.copy(), 0.0
    ppm = float(stream(seed, "timing/clock").normal(0.0, cfg.clock_ppm * cfg.severity))
    lim = 0.3 / rate_hz
    jitter = np.clip(stream(seed, "timing/jitter").normal(0.0, cfg.jitter_s * cfg.severity, n), -lim, lim)
    jitter[:1] = np.abs(jitter[:1])  # no stamp before the recording's start (t0_ns)
    return t_true, t_true * (1.0 + ppm * 1e-6) + jitter, ppm
