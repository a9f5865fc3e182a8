"""Sensor-to-segment calibration (thesis §5.5.1 eq. 5.3–5.7, §7.4.4 eq. 7.2a–b).

Frames. A sensor ``S_i`` reports ``q_earth_from_sensor`` in its *perceived* earth frame ``I_i``
(fusion output, ENU up to a small heading error). The common world ``G`` is the root (pelvis)
sensor's earth frame. A segment ``B_i`` is the SMPL frame of the joint that rotates it (x left, y up,
z forward in the T-pose). The calibration holds per sensor

* ``q_segment_from_sensor`` = R^{B_iS_i} (the mounting) and
* ``q_world_from_earth`` = R^{GI_i} (a rotation about world up only; identity for the root),

and :meth:`AnatomyCalibration.apply` is eq. 7.2a–b:
``q_world_from_segment = q_world_from_earth ⊗ q_earth_from_sensor ⊗ q_segment_from_sensor⁻¹``.

What one static pose can tell (the choice behind :func:`calibrate_static`). In the I-pose every
segment's orientation in the body frame is known (the body model, :mod:`.reference`); the subject's
heading ψ is not. Per sensor the I-pose gives one orientation, 3 numbers, against 4 unknowns (3 of
the mounting, 1 of the earth heading offset): a heading offset of the earth frame and a rotation of
the mounting about the segment's I-pose vertical produce *the same* reading, so they cannot be
separated from one pose; and for the root, its mounting about vertical cannot be told from the
subject's heading. We choose:

* the whole residual goes into the mounting; ``q_world_from_earth`` = identity. Random strap
  rotations (up to 30° in practice) are far larger than the earth-frame heading offsets a calibrated
  fusion leaves (a few degrees), so this is the smaller error. Consequence: an earth heading offset δ
  present at calibration is baked into the mounting as a rotation about the segment's I-pose vertical;
  it is exact in the I-pose and gives an error of at most |δ|·|sin(θ/2)|·2 ≈ δ·θ for a segment turned
  by θ away from it. Drift correction (:mod:`.drift`) then tracks changes of the offset from there.
* ψ is taken from the root sensor (as §7.4.4 takes R^{TG} from the root) with the pelvis mounting the
  rotation closest to its nominal one (the site's ``q_segment_from_sensor``): a tilted pelvis strap is
  recovered exactly, but a pelvis strap rotated about vertical by ε makes the subject appear to face
  ε off. Every mounting then absorbs the same ε about its segment's I-pose vertical: the I-pose itself
  is reproduced exactly (also root-relative), but each segment's motion is seen from a heading ε off
  (a flexion θ is read about an axis turned by ε: an error of 4·sin(θ/2)·sin(ε/2), 10° for θ = 60°, ε = 10°).
  Measured on noiseless data with random 30° mountings: the static mounting errors are exactly this
  common rotation about vertical (tilt errors < 0.1°); the functional calibration removes it.

:func:`calibrate_functional` adds the movement axes (eq. 5.4–5.7): the gyro axis is measured in the
sensor frame, immune to earth heading, so it fixes the mounting completely; the earth heading offsets
and ψ then follow and are stored (this is how the two become separable).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from imocap.core import rotations as rot
from imocap.core.anatomy import reference as ref
from imocap.core.anatomy.stillness import mean_orientation, spread_deg
from imocap.core.body.sites import DEFAULT_SITES, SensorSite
from imocap.core.motion.subject import Subject

FORMAT = "imocap.anatomy_calibration"
VERSION = 1
ROOT_SEGMENT = "pelvis"


class CalibrationRejected(ValueError):
    """A calibration that must not be used; the message says, in clinical words, what to repeat."""


@dataclass(frozen=True, eq=False)
class AnatomyCalibration:
    """The sensor-to-segment calibration of one subject (S sensors).

    sensors: [S] sensor names; segments: [S] SMPL joint names that rotate each sensor's segment;
    q_segment_from_sensor: [S, 4] R^{B_iS_i}; q_world_from_earth: [S, 4] R^{GI_i}, each sensor's
    perceived earth frame to the common world (heading only; identity for the root);
    q_reference_segment: [S, 4] q_smpl_from_segment of the I-pose the calibration assumed (body
    frame, x left, y up, z forward; for neutral-pose detection and drift correction); method:
    "static" | "functional"; quality: figures of merit (degrees unless the key says otherwise);
    t_ns: hub time of the calibration (end of the I-pose); subject: subject id;
    q_world_from_body: [4] q_world_from_smpl of the subject at calibration (R^{GT}, its inverse is
    eq. 7.2d's R^{TG}); None when unknown.
    """

    sensors: tuple[str, ...]
    segments: tuple[str, ...]
    q_segment_from_sensor: np.ndarray
    q_world_from_earth: np.ndarray
    q_reference_segment: np.ndarray
    method: str
    quality: dict[str, float]
    t_ns: int
    subject: str
    q_world_from_body: np.ndarray | None = None

    def __post_init__(self) -> None:
        S = len(self.sensors)
        if len(self.segments) != S:
            raise ValueError(f"anatomy calibration: {S} sensors but {len(self.segments)} segments")
        for name in ("q_segment_from_sensor", "q_world_from_earth", "q_reference_segment"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.shape != (S, 4):
                raise ValueError(f"anatomy calibration: {name} has shape {a.shape}, expected ({S}, 4)")
            object.__setattr__(self, name, rot.normalize(a))
        if self.method not in ("static", "functional"):
            raise ValueError(f"anatomy calibration: method {self.method!r} is not 'static' or 'functional'")

    @property
    def root_index(self) -> int:
        """Index of the root (pelvis) sensor."""
        return self.segments.index(ROOT_SEGMENT)

    def index(self, sensor: str) -> int:
        """Position of ``sensor`` in :attr:`sensors`; ValueError naming the known ones otherwise."""
        try:
            return self.sensors.index(sensor)
        except ValueError:
            raise ValueError(
                f"anatomy: sensor '{sensor}' is not in this calibration (known: {', '.join(self.sensors)})"
            ) from None

    def apply(self, q_world_from_sensor: np.ndarray, q_world_from_earth: np.ndarray | None = None) -> np.ndarray:
        """Eq. 7.2a–b: segment orientations from sensor orientations.

        q_world_from_sensor: [..., S, 4] each sensor's fusion output (its perceived earth frame), in
        :attr:`sensors` order; q_world_from_earth: [..., S, 4] offsets to use instead of the stored
        ones (drift-corrected). Returns q_world_from_segment [..., S, 4] (ENU).
        """
        q = np.asarray(q_world_from_sensor, dtype=float)
        if q.shape[-2:] != (len(self.sensors), 4):
            raise ValueError(f"anatomy: orientations have shape {q.shape}, expected [..., {len(self.sensors)}, 4]")
        off = self.q_world_from_earth if q_world_from_earth is None else q_world_from_earth
        return rot.mul(rot.mul(off, q), rot.conj(self.q_segment_from_sensor))

    def check_matches(self, sensors: Sequence[str], segments: Sequence[str] | None = None) -> None:
        """ValueError unless this calibration is for exactly these sensors (and segments)."""
        if tuple(sensors) != self.sensors or (segments is not None and tuple(segments) != self.segments):
            raise ValueError(
                f"anatomy: this calibration is for sensors {', '.join(self.sensors)} on segments "
                f"{', '.join(self.segments)}; the subject has {', '.join(sensors)}"
                + (f" on {', '.join(segments)}" if segments is not None else "")
                + ": calibrate this subject again"
            )

    def to_json(self) -> dict:
        """A JSON-serialisable dict (versioned)."""
        return {
            "format": FORMAT,
            "version": VERSION,
            "subject": self.subject,
            "method": self.method,
            "t_ns": int(self.t_ns),
            "sensors": list(self.sensors),
            "segments": list(self.segments),
            "q_segment_from_sensor": np.asarray(self.q_segment_from_sensor).tolist(),
            "q_world_from_earth": np.asarray(self.q_world_from_earth).tolist(),
            "q_reference_segment": np.asarray(self.q_reference_segment).tolist(),
            "q_world_from_body": None
            if self.q_world_from_body is None
            else np.asarray(self.q_world_from_body).tolist(),
            "quality": {k: float(v) for k, v in self.quality.items()},
        }

    @classmethod
    def from_json(
        cls, d: Mapping, *, sensors: Sequence[str] | None = None, segments: Sequence[str] | None = None
    ) -> AnatomyCalibration:
        """Read :meth:`to_json` output; ValueError for another format/version, or (when given) for a
        calibration of other sensors or segments than ``sensors``/``segments``."""
        if not isinstance(d, Mapping) or d.get("format") != FORMAT:
            raise ValueError(f"anatomy: not an anatomy calibration (expected format '{FORMAT}')")
        if d.get("version") != VERSION:
            raise ValueError(
                f"anatomy: calibration version {d.get('version')} is not supported (this imocap reads version "
                f"{VERSION}); calibrate the subject again"
            )
        try:
            cal = cls(
                sensors=tuple(d["sensors"]),
                segments=tuple(d["segments"]),
                q_segment_from_sensor=np.array(d["q_segment_from_sensor"], dtype=float),
                q_world_from_earth=np.array(d["q_world_from_earth"], dtype=float),
                q_reference_segment=np.array(d["q_reference_segment"], dtype=float),
                method=str(d["method"]),
                quality=dict(d.get("quality", {})),
                t_ns=int(d["t_ns"]),
                subject=str(d.get("subject", "")),
                q_world_from_body=None if d.get("q_world_from_body") is None else np.array(d["q_world_from_body"]),
            )
        except KeyError as e:
            raise ValueError(f"anatomy: calibration lacks '{e.args[0]}'") from None
        if sensors is not None:
            cal.check_matches(sensors, segments)
        elif segments is not None and tuple(segments) != cal.segments:
            cal.check_matches(cal.sensors, segments)
        return cal


@dataclass(frozen=True)
class StaticCalibrationParams:
    """Quality thresholds of the static I-pose calibration."""

    min_duration_s: float = 1.0  # s, shortest I-pose accepted (thesis: 1–2 s)
    max_motion_deg: float = 2.0  # deg, largest angle of any sensor's orientation from its window mean
    max_acc_spread_deg: float = 2.0  # deg, RMS angle of the normalised accelerometer from its mean (if given)
    max_mounting_deg: float | None = None  # deg, refuse a mounting further than this from the site's nominal one
    default_rate_hz: float = 60.0  # Hz, assumed sample rate when no t_ns is given


def _sites_for(sensors: Sequence[str], sites: Sequence[SensorSite]) -> list[SensorSite]:
    known = {s.name: s for s in sites}
    unknown = [s for s in sensors if s not in known]
    if unknown:
        raise ValueError(f"anatomy: unknown sensor(s) {', '.join(unknown)} (known sites: {', '.join(known)})")
    missing = [s.name for s in sites if s.name not in sensors]
    if missing:
        raise CalibrationRejected(
            f"no data from the {' and '.join(missing)} sensor{'s' if len(missing) > 1 else ''}: check "
            f"{'they are' if len(missing) > 1 else 'it is'} switched on and strapped on, then repeat"
        )
    out = [known[s] for s in sensors]
    if ROOT_SEGMENT not in [s.segment for s in out]:
        raise CalibrationRejected("no pelvis sensor: the calibration needs one on the pelvis")
    return out


def _duration_s(T: int, t_ns: np.ndarray | None, rate_hz: float) -> float:
    if t_ns is not None and len(t_ns) >= 2:
        return float(np.int64(t_ns[-1]) - np.int64(t_ns[0])) * 1e-9 + 1.0 / rate_hz
    return T / rate_hz


def _check_still(
    q: np.ndarray,
    sensors: Sequence[str],
    acc: np.ndarray | None,
    duration: float,
    p: StaticCalibrationParams,
    what: str,
) -> tuple[np.ndarray, dict[str, float]]:
    """Window checks; returns (mean orientations [S, 4], quality)."""
    T = q.shape[0]
    if duration < 0.99 * p.min_duration_s:  # 1 %: clock-rate error and jitter of the stamps
        raise CalibrationRejected(
            f"the {what} lasted {duration:.1f} s; hold it still for at least {p.min_duration_s:.0f} s and repeat"
        )
    for s, name in enumerate(sensors):
        bad = int(np.sum(~np.all(np.isfinite(q[:, s]), axis=-1)))
        if bad:
            raise CalibrationRejected(
                f"the {name} sensor gave no orientation for {bad} of {T} samples of the {what}; "
                "check its connection and repeat"
            )
    mean = mean_orientation(q)
    spread = spread_deg(q, mean)
    quality = {}
    worst = int(np.argmax(spread))
    for s, name in enumerate(sensors):
        quality[f"motion_deg.{name}"] = float(spread[s])
    if spread[worst] > p.max_motion_deg:
        raise CalibrationRejected(
            f"the {sensors[worst]} sensor moved during the {what} ({spread[worst]:.1f}° in {duration:.1f} s); "
            "stand still and repeat"
        )
    if acc is not None:
        a = np.asarray(acc, dtype=float)
        n = np.linalg.norm(a, axis=-1, keepdims=True)
        u = a / np.maximum(n, 1e-9)
        m = np.nanmean(u, axis=0)
        m /= np.maximum(np.linalg.norm(m, axis=-1, keepdims=True), 1e-9)
        ang = np.rad2deg(np.arccos(np.clip(np.sum(u * m[None], -1), -1, 1)))
        rms = np.sqrt(np.nanmean(ang**2, axis=0))
        w = int(np.nanargmax(rms))
        if rms[w] > p.max_acc_spread_deg:
            raise CalibrationRejected(
                f"the {sensors[w]} sensor moved during the {what} (its accelerometer swayed {rms[w]:.1f}° RMS); "
                "stand still and repeat"
            )
    return mean, quality


def _closest_heading(q_world_from_sensor: np.ndarray, q_body_from_segment: np.ndarray, q_nominal: np.ndarray) -> float:
    """Heading ψ (rad) such that the mounting conj(Qz(ψ)·Q_ENU·q_ref)·q_obs is closest to q_nominal.

    C(ψ) = A·Qz(−ψ)·B with A = conj(q_nominal)·conj(Q_ENU·q_ref), B = q_obs; its scalar part is
    cos(ψ/2)·(AB)_w − sin(ψ/2)·(A k B)_w, largest in magnitude at ψ/2 = atan2(−(AkB)_w, (AB)_w).
    """
    A = rot.mul(rot.conj(q_nominal), rot.conj(rot.mul(ref.world_from_body(0.0), q_body_from_segment)))
    k = np.array([0.0, 0.0, 0.0, 1.0])
    w1 = rot.mul(A, q_world_from_sensor)[0]
    w2 = rot.mul(rot.mul(A, k), q_world_from_sensor)[0]
    return float(ref.wrap(2.0 * np.arctan2(-w2, w1)))


@dataclass
class _StaticSolution:
    mean: np.ndarray  # [S, 4] mean sensor orientations in the I-pose
    psi: float  # rad, subject heading
    q_segment_from_sensor: np.ndarray  # [S, 4]
    q_reference: np.ndarray  # [S, 4] q_smpl_from_segment
    quality: dict[str, float] = field(default_factory=dict)
    t_ns: int = 0


def _solve_static(q, sensors, t_ns, acc, rate_hz, params, subject, sites, what="I-pose") -> _StaticSolution:
    q = np.asarray(q, dtype=float)
    sensors = tuple(str(s) for s in sensors)
    if q.ndim != 3 or q.shape[1:] != (len(sensors), 4):
        raise ValueError(f"anatomy: orientations have shape {q.shape}, expected [T, {len(sensors)}, 4]")
    if acc is not None and np.shape(acc) != (q.shape[0], len(sensors), 3):
        raise ValueError(f"anatomy: acc has shape {np.shape(acc)}, expected {(q.shape[0], len(sensors), 3)}")
    site_list = _sites_for(sensors, sites)
    if q.shape[0] == 0:
        raise CalibrationRejected(f"no samples in the {what}; hold it still for {params.min_duration_s:.0f} s")
    rate = rate_hz or params.default_rate_hz
    duration = _duration_s(q.shape[0], None if t_ns is None else np.asarray(t_ns), rate)
    mean, quality = _check_still(q, sensors, acc, duration, params, what)
    segments = [s.segment for s in site_list]
    q_ref = ref.i_pose_reference(segments, subject)
    r = segments.index(ROOT_SEGMENT)
    nominal = np.array([s.q_segment_from_sensor for s in site_list], dtype=float)
    psi = _closest_heading(mean[r], q_ref[r], rot.normalize(nominal[r]))
    W = rot.mul(ref.world_from_body(psi), q_ref)  # [S, 4] q_world_from_segment in the I-pose
    mount = rot.canonical(rot.mul(rot.conj(W), mean))
    off_nominal = np.rad2deg(rot.angle_between(mount, rot.normalize(nominal)))
    for s, name in enumerate(sensors):
        quality[f"mounting_deg.{name}"] = float(off_nominal[s])
    if params.max_mounting_deg is not None and off_nominal.max() > params.max_mounting_deg:
        w = int(np.argmax(off_nominal))
        raise CalibrationRejected(
            f"the {sensors[w]} sensor sits {off_nominal[w]:.0f}° away from its expected placement on the "
            f"{segments[w]} segment: check it is on the right body part and the subject is in the I-pose"
        )
    quality["heading_deg"] = float(np.rad2deg(psi))
    quality["duration_s"] = duration
    t_end = int(np.asarray(t_ns)[-1]) if t_ns is not None and len(t_ns) else 0
    return _StaticSolution(mean, psi, mount, q_ref, quality, t_end)


def calibrate_static(
    q_world_from_sensor: np.ndarray,
    sensors: Sequence[str],
    *,
    t_ns: np.ndarray | None = None,
    acc: np.ndarray | None = None,
    params: StaticCalibrationParams = StaticCalibrationParams(),
    subject: Subject | None = None,
    subject_id: str = "",
    rate_hz: float | None = None,
    sites: Sequence[SensorSite] = DEFAULT_SITES,
) -> AnatomyCalibration:
    """The static I-pose calibration of §7.4.4 (eq. 7.2a–b) for the six sensors.

    q_world_from_sensor: [T, S, 4] fusion output during the I-pose (T samples, the window only);
    sensors: [S] names (sites in ``sites``; all of them must be present); t_ns: [T] int64 hub time
    (duration check; None: ``rate_hz`` or params.default_rate_hz); acc: [T, S, 3] m/s² optional
    accelerometer (extra stillness check); subject: the body whose I-pose is assumed (None: nominal);
    subject_id: stored in the result.

    Returns an :class:`AnatomyCalibration` with method "static", ``q_world_from_earth`` identity (see
    the module docstring for why) and quality keys ``motion_deg.<sensor>``, ``mounting_deg.<sensor>``
    (angle from the site's nominal mounting), ``heading_deg`` (subject heading from north,
    counter-clockwise), ``duration_s``. Raises :class:`CalibrationRejected` for motion, a too short
    window, NaN or missing sensors; ValueError for wrong shapes or unknown sensors.
    """
    sol = _solve_static(q_world_from_sensor, sensors, t_ns, acc, rate_hz, params, subject, sites)
    S = len(sol.mean)
    segments = tuple(s.segment for s in _sites_for(tuple(sensors), sites))
    return AnatomyCalibration(
        sensors=tuple(str(s) for s in sensors),
        segments=segments,
        q_segment_from_sensor=sol.q_segment_from_sensor,
        q_world_from_earth=rot.identity((S,)),
        q_reference_segment=sol.q_reference,
        method="static",
        quality=sol.quality,
        t_ns=sol.t_ns,
        subject=subject_id,
        q_world_from_body=ref.world_from_body(sol.psi),
    )


# --- functional calibration (eq. 5.4–5.7) ---------------------------------------------------------

#: Movement (name in imocap.core.motion.functional's meta['segments']) → words for a clinician.
MOVEMENT_WORDS = {
    "leg_swing_left": "left hip swing",
    "leg_swing_right": "right hip swing",
    "arm_swing_left": "left shoulder swing",
    "arm_swing_right": "right shoulder swing",
    "trunk_flexion": "forward trunk bend",
}


def movement_for(segment: str) -> str:
    """The functional movement whose axis calibrates ``segment`` (SMPL joint name)."""
    for side in ("left", "right"):
        if segment in (f"{side}_hip", f"{side}_knee", f"{side}_ankle", f"{side}_foot"):
            return f"leg_swing_{side}"
        if segment in (f"{side}_collar", f"{side}_shoulder", f"{side}_elbow", f"{side}_wrist", f"{side}_hand"):
            return f"arm_swing_{side}"
    return "trunk_flexion"


@dataclass(frozen=True)
class FunctionalCalibrationParams:
    """Quality thresholds of the functional calibration (plus the I-pose's, ``static``)."""

    static: StaticCalibrationParams = field(default_factory=StaticCalibrationParams)
    min_rate: float = 0.3  # rad/s, samples turning slower than this do not count in the axis spread
    max_axis_spread_deg: float = 12.0  # deg, RMS angle (|ω|²-weighted) of the instantaneous axis from the mean axis
    min_range_deg: float = 20.0  # deg, smallest swing range about the axis accepted
    min_axis_from_vertical_deg: float = 45.0  # deg, the axis must be this far from the I-pose vertical
    max_heading_offset_deg: float = 20.0  # deg, largest earth heading offset of a sensor against the root


def _windows(windows) -> dict[str, tuple[int, int]]:
    """Name → (start, stop) frames from a mapping or a meta['segments'] list (first occurrence wins)."""
    out: dict[str, tuple[int, int]] = {}
    items = windows.items() if isinstance(windows, Mapping) else ((w["name"], (w["start"], w["stop"])) for w in windows)
    for name, (a, b) in items:
        out.setdefault(str(name), (int(a), int(b)))
    return out


def _triad(u_a: np.ndarray, n_a: np.ndarray, u_b: np.ndarray, n_b: np.ndarray) -> np.ndarray:
    """q_b_from_a mapping u_a exactly onto u_b and n_a as close as possible onto n_b (eq. 5.5–5.7).

    The primary vector u (vertical) is kept; n is orthogonalised against it by cross products.
    """

    def basis(u, n):
        u = u / np.linalg.norm(u)
        w = np.cross(u, n)
        w /= np.linalg.norm(w)
        return np.stack([u, w, np.cross(u, w)], axis=-1)  # columns

    return rot.from_matrix(basis(u_b, n_b) @ basis(u_a, n_a).T)


def _movement_axis(omega: np.ndarray, dt: np.ndarray, p: FunctionalCalibrationParams, words: str):
    """(unit axis [3] in the sensor frame, spread deg, range deg) of body rates omega [N, 3] rad/s."""
    ok = np.all(np.isfinite(omega), axis=-1)
    omega, dt = omega[ok], dt[ok]
    speed = np.linalg.norm(omega, axis=-1)
    fast = speed > p.min_rate
    if fast.sum() < 3:
        raise CalibrationRejected(f"the {words} was too small or too slow to measure: repeat it, moving further")
    M = omega.T @ omega
    _, vec = np.linalg.eigh(M)
    n = vec[:, -1]
    cosang = np.abs(omega[fast] @ n) / speed[fast]
    ang = np.arccos(np.clip(cosang, -1.0, 1.0))
    wgt = speed[fast] ** 2
    spread = float(np.rad2deg(np.sqrt(np.sum(wgt * ang**2) / np.sum(wgt))))
    theta = np.cumsum((omega @ n) * dt)
    rng = float(np.rad2deg(theta.max() - theta.min()))
    if rng < p.min_range_deg:
        raise CalibrationRejected(
            f"the {words} was too small ({rng:.0f}° range): repeat it, moving at least {p.min_range_deg:.0f}°"
        )
    if spread > p.max_axis_spread_deg:
        raise CalibrationRejected(
            f"the {words}'s axis is inconsistent ({spread:.0f}° RMS off its mean axis): repeat it, moving in one plane"
        )
    return n, spread, rng


def calibrate_functional(
    q_world_from_sensor: np.ndarray,
    sensors: Sequence[str],
    windows: Mapping[str, tuple[int, int]] | Sequence[Mapping],
    *,
    t_ns: np.ndarray | None = None,
    rate_hz: float | None = None,
    gyr: np.ndarray | None = None,
    acc: np.ndarray | None = None,
    params: FunctionalCalibrationParams = FunctionalCalibrationParams(),
    subject: Subject | None = None,
    subject_id: str = "",
    sites: Sequence[SensorSite] = DEFAULT_SITES,
) -> AnatomyCalibration:
    """I-pose plus functional movements (eq. 5.3–5.7), orthogonalised; separates mounting and earth heading.

    q_world_from_sensor: [T, S, 4] fusion output over the whole sequence; sensors: [S] names;
    windows: frame ranges [start, stop) by name — 'i_pose' and the movements of :data:`MOVEMENT_WORDS`
    (a mapping, or imocap.core.motion.functional's ``meta['segments']`` list); t_ns: [T] int64 (None:
    ``rate_hz`` spacing); gyr: [T, S, 3] rad/s optional (default: body rates from consecutive
    orientations, which a constant earth offset does not change); acc: [T, S, 3] optional (I-pose
    stillness check).

    Per sensor: the I-pose vertical u_s (eq. 5.3, in the sensor frame) and the movement's axis n_s, the
    principal axis of the body rates (eq. 5.4; the thesis' *average* of normalised rates cancels for a
    back-and-forth swing, so we take the dominant eigenvector of Σωωᵀ and fix its sign with the static
    solution) are matched to the same two directions of the segment in the body model's I-pose (up,
    and the body's left–right axis) with the vertical kept exactly and the axis orthogonalised
    (eq. 5.5–5.7). Then the subject heading ψ comes from the root and each sensor's earth heading
    offset R^{GI_i} from the I-pose residual (quality ``heading_offset_deg.<sensor>``; the residual tilt,
    which no heading can explain, is ``tilt_residual_deg.<sensor>``; ``axis_vs_ipose_deg.<sensor>`` is
    the angle between the measured axis and the one the I-pose alone predicts — a sloppy I-pose or a
    wrong movement shows there, unless the error is a rotation about that axis).

    Raises :class:`CalibrationRejected` for a bad I-pose (see :func:`calibrate_static`), a movement
    that is missing, too small, or turns about an inconsistent or vertical axis, or a sensor whose
    heading disagrees with the root's by more than ``max_heading_offset_deg``.
    """
    q = np.asarray(q_world_from_sensor, dtype=float)
    sensors = tuple(str(s) for s in sensors)
    win = _windows(windows)
    if "i_pose" not in win:
        raise ValueError("anatomy: functional calibration needs an 'i_pose' window")
    T = q.shape[0]
    rate = rate_hz or params.static.default_rate_hz
    t = np.asarray(t_ns, dtype=np.int64) if t_ns is not None else np.rint(np.arange(T) * 1e9 / rate).astype(np.int64)
    a, b = win["i_pose"]
    sol = _solve_static(
        q[a:b], sensors, t[a:b], None if acc is None else np.asarray(acc)[a:b], rate, params.static, subject, sites
    )
    site_list = _sites_for(sensors, sites)
    segments = tuple(s.segment for s in site_list)
    quality = dict(sol.quality)
    mount = np.empty((len(sensors), 4))
    for s, name in enumerate(sensors):
        move = movement_for(segments[s])
        words = MOVEMENT_WORDS.get(move, move.replace("_", " "))
        if move not in win:
            raise CalibrationRejected(f"the {words} is missing: do it (the {name} sensor needs it)")
        ma, mb = win[move]
        if mb - ma < 3:
            raise CalibrationRejected(f"the {words} is too short: repeat it")
        dt = np.diff(t[ma:mb]).astype(float) * 1e-9
        if gyr is not None:
            omega = np.asarray(gyr, dtype=float)[ma : mb - 1, s]
        else:
            omega = rot.relative_rate(q[ma : mb - 1, s], q[ma + 1 : mb, s], dt)
        n_s, spread, rng = _movement_axis(omega, dt, params, words)
        u_s = rot.rotate(rot.conj(sol.mean[s]), ref.UP_WORLD)
        v_b = rot.rotate(rot.conj(sol.q_reference[s]), ref.UP_SMPL)
        n_b = rot.rotate(rot.conj(sol.q_reference[s]), ref.LATERAL_SMPL)
        if np.rad2deg(np.arccos(min(1.0, abs(float(n_s @ u_s))))) < params.min_axis_from_vertical_deg:
            raise CalibrationRejected(f"the {words} turned about a nearly vertical axis: repeat it, swinging forward")
        n_pred = rot.rotate(rot.conj(sol.q_segment_from_sensor[s]), n_b)
        if n_s @ n_pred < 0:
            n_s = -n_s
        # the I-pose and the movement disagree (sloppy I-pose, wrong movement), except about the axis itself
        quality[f"axis_vs_ipose_deg.{name}"] = float(np.rad2deg(np.arccos(np.clip(n_s @ n_pred, -1.0, 1.0))))
        mount[s] = _triad(u_s, n_s, v_b, n_b)
        quality[f"axis_spread_deg.{name}"] = spread
        quality[f"range_deg.{name}"] = rng
    r = segments.index(ROOT_SEGMENT)
    W_root = rot.mul(sol.mean[r], rot.conj(mount[r]))
    psi = float(ref.heading_of(rot.mul(W_root, rot.conj(rot.mul(ref.world_from_body(0.0), sol.q_reference[r])))))
    W = rot.mul(ref.world_from_body(psi), sol.q_reference)
    C = rot.mul(rot.mul(W, mount), rot.conj(sol.mean))  # [S, 4] q_world_from_earth, ideally heading only
    delta = ref.heading_of(C)
    delta[r] = 0.0
    off = ref.heading_rotation(delta)
    tilt = np.rad2deg(rot.angle_between(C, off))
    for s, name in enumerate(sensors):
        quality[f"heading_offset_deg.{name}"] = float(np.rad2deg(delta[s]))
        quality[f"tilt_residual_deg.{name}"] = float(tilt[s])
    worst = int(np.argmax(np.abs(delta)))
    if np.rad2deg(abs(delta[worst])) > params.max_heading_offset_deg:
        raise CalibrationRejected(
            f"the {sensors[worst]} sensor's heading disagrees with the pelvis sensor's by "
            f"{np.rad2deg(abs(delta[worst])):.0f}°: check its magnetometer calibration and placement, then repeat"
        )
    quality["heading_deg"] = float(np.rad2deg(psi))
    return AnatomyCalibration(
        sensors=sensors,
        segments=segments,
        q_segment_from_sensor=rot.canonical(mount),
        q_world_from_earth=off,
        q_reference_segment=sol.q_reference,
        method="functional",
        quality=quality,
        t_ns=sol.t_ns,
        subject=subject_id,
        q_world_from_body=ref.world_from_body(psi),
    )
