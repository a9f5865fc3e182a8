"""Magnetic field at the sensors: Earth field plus indoor disturbances (thesis eq. 3.3 d, §4.6 exp. 4).

All fields in µT, positions in m, ENU world (floor at z = 0). A field source answers
``field(pos [N, S, 3], t [N], earth [3]) -> [N, S, 3]``; an environment sums the Earth field and
its sources.

Physics used:
- point dipole of moment m (A·m²) at distance r: B = µ0/(4π)·(3 r̂ (r̂·m) − m)/r³, with
  µ0/(4π) = 0.1 µT·m³/(A·m²);
- a ferrous (soft-iron) object is a highly permeable sphere of radius a magnetised by the local
  Earth field B_e: its field outside is (a/r)³ (3 r̂ (r̂·B_e) − B_e) (the µ_r → ∞ limit). It scales
  with the ambient field, as soft iron does; the thesis' 5 cm cube is a sphere of a = 3.1 cm;
- a magnet (hard iron) is a dipole of fixed moment; a stack of small NdFeB magnets has ~1 A·m²
  and gives 100–500 µT at 7–13 cm (thesis: 100–500 µT).

Environments (``make_environment``): ``homogeneous`` (Earth only), ``indoor`` (a building floor
whose reinforcement steel and furniture make the field vary along any walk), ``floor`` (``indoor``
plus a reinforcement mesh just under the floor: near the floor the field varies along the leg),
``magnet`` (Earth plus the scripted ferrous-block and magnet approaches of experiment 4), and
``indoor+magnet`` / ``floor+magnet``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

#: µ0/(4π) in µT·m³ per A·m²: B[µT] = MU0_4PI · (3 r̂(r̂·m) − m) / r³ for m in A·m², r in m.
MU0_4PI = 0.1


@dataclass(frozen=True)
class EarthField:
    """Homogeneous geomagnetic field.

    intensity_ut: total intensity (µT); dip_deg: inclination below the horizontal (+ northern
    hemisphere, field points down); declination_deg: angle of magnetic north east of ENU north.
    Default: Kaiserslautern (WMM, ≈ 48.6 µT, dip 64.6°), declination 0 so that ENU north is
    magnetic north.
    """

    intensity_ut: float = 48.6
    dip_deg: float = 64.6
    declination_deg: float = 0.0

    @property
    def vector(self) -> np.ndarray:
        """[3] µT, the field in ENU."""
        dip, dec = np.deg2rad(self.dip_deg), np.deg2rad(self.declination_deg)
        h = self.intensity_ut * np.cos(dip)
        return np.array([h * np.sin(dec), h * np.cos(dec), -self.intensity_ut * np.sin(dip)])


def dipole_field(r: np.ndarray, moment: np.ndarray, r_min: float = 1e-3) -> np.ndarray:
    """Field of point dipoles, in µT.

    r: [..., 3] m, vector from the dipole to the field point; moment: [..., 3] A·m² (broadcast).
    Distances below r_min (m) are clamped to avoid the singularity. Returns [..., 3] µT.
    """
    d = np.maximum(np.linalg.norm(r, axis=-1, keepdims=True), r_min)
    rh = r / d
    return MU0_4PI * (3.0 * rh * np.sum(rh * moment, axis=-1, keepdims=True) - moment) / d**3


def induced_sphere_field(
    r: np.ndarray, radius: np.ndarray, ambient: np.ndarray, clearance_m: float = 0.0
) -> np.ndarray:
    """Disturbance (µT) of a highly permeable sphere of radius [..] m in an ambient field [..., 3] µT.

    r: [..., 3] m from the sphere's centre; distances below radius + clearance_m are clamped there (a
    sensor cannot enter the object). Equals a dipole of moment 4π a³ B/µ0.
    """
    radius = np.asarray(radius, dtype=float)[..., None]
    d = np.maximum(np.linalg.norm(r, axis=-1, keepdims=True), radius + clearance_m)
    rh = r / np.maximum(np.linalg.norm(r, axis=-1, keepdims=True), 1e-12)
    return (radius / d) ** 3 * (3.0 * rh * np.sum(rh * ambient, axis=-1, keepdims=True) - ambient)


# --- indoor field: steel and furniture on a hashed grid (infinite, deterministic, no bounding box) --------


def _splitmix64(x: np.ndarray) -> np.ndarray:
    """Vectorised splitmix64 finaliser on uint64 (wrapping arithmetic)."""
    x = (x + np.uint64(0x9E3779B97F4A7C15)) & np.uint64(0xFFFFFFFFFFFFFFFF)
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


def _cell_uniforms(seed: int, ix: np.ndarray, iy: np.ndarray, n: int) -> np.ndarray:
    """n independent uniforms in (0, 1) per grid cell [C] → [C, n], a pure function of (seed, ix, iy)."""
    with np.errstate(over="ignore"):
        base = _splitmix64(np.uint64(seed & 0xFFFFFFFF) * np.uint64(0x100000001B3) + np.uint64(0x51ED))
        hx = _splitmix64(base ^ (ix.astype(np.int64).astype(np.uint64) * np.uint64(0x9E3779B1)))
        h = _splitmix64(hx ^ (iy.astype(np.int64).astype(np.uint64) * np.uint64(0x85EBCA77)))
        k = np.arange(n, dtype=np.uint64)
        u = _splitmix64(h[:, None] ^ (k[None] * np.uint64(0xC2B2AE3D27D4EB4F)))
    return ((u >> np.uint64(11)).astype(np.float64) + 0.5) / float(1 << 53)


def _normals(u1: np.ndarray, u2: np.ndarray) -> np.ndarray:
    """Standard normals from pairs of uniforms (Box–Muller)."""
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)


@dataclass(frozen=True)
class IndoorField:
    """A building floor whose magnetic field varies with position (a corridor walk sees it change).

    Every cell of a horizontal grid (cell_m) holds one dipole of reinforcement steel under the floor
    (depth uniform in depth_m, moment log-normal around moment_am2 with log-σ moment_log_sd, random
    direction) and, with probability ferrous_prob, a ferrous object (sphere radius in ferrous_radius_m at
    a height in ferrous_height_m) magnetised by the Earth field; a sensor passing through such an object
    is kept ferrous_clearance_m from its surface (the path knows nothing of the furniture). The grid is
    infinite and each cell's content is a hash of (seed, cell), so any path gets a deterministic field
    without a bounding box.
    Sources farther than cutoff_m horizontally are left out, with a smooth taper over the last
    taper_m (a typical source contributes ≲ 0.3 µT there, so the taper bends Maxwell's equations only
    at that level). Tuned so the field norm at 1 m height stays within
    about ±10 µT of the Earth field and near the floor (0.3 m) spreads over ~25–75 µT (thesis §4.6:
    25–88 µT observed indoors).
    """

    seed: int = 0
    cell_m: float = 1.0
    depth_m: tuple[float, float] = (0.15, 0.6)
    moment_am2: float = 12.0
    moment_log_sd: float = 0.6
    ferrous_prob: float = 0.08
    ferrous_radius_m: tuple[float, float] = (0.1, 0.25)
    ferrous_clearance_m: float = 0.1
    ferrous_height_m: tuple[float, float] = (0.2, 1.2)
    cutoff_m: float = 3.0
    taper_m: float = 1.0
    chunk: int = 1200
    static = True  # time-independent: may be evaluated at a reduced rate and interpolated

    def sources_in(self, lo: np.ndarray, hi: np.ndarray) -> dict[str, np.ndarray]:
        """Sources of every cell whose centre is within cutoff of the box [lo, hi] (m, xy).

        Returns arrays: cell_xy [C, 2]; dip_pos [C, 3] m; dip_moment [C, 3] A·m²; fer_pos [C, 3] m;
        fer_radius [C] m (0 where the cell has no ferrous object).
        """
        c = self.cell_m
        i0 = np.floor((lo - self.cutoff_m) / c).astype(int)
        i1 = np.floor((hi + self.cutoff_m) / c).astype(int)
        ix, iy = np.meshgrid(np.arange(i0[0], i1[0] + 1), np.arange(i0[1], i1[1] + 1), indexing="ij")
        ix, iy = ix.ravel(), iy.ravel()
        u = _cell_uniforms(self.seed, ix, iy, 16)
        cell = np.stack([ix, iy], -1).astype(float) * c
        dip_pos = np.stack(
            [cell[:, 0] + u[:, 0] * c, cell[:, 1] + u[:, 1] * c, -(self.depth_m[0] + u[:, 2] * np.ptp(self.depth_m))],
            -1,
        )
        direction = np.stack([_normals(u[:, 3], u[:, 4]), _normals(u[:, 5], u[:, 6]), _normals(u[:, 7], u[:, 8])], -1)
        direction /= np.maximum(np.linalg.norm(direction, axis=-1, keepdims=True), 1e-12)
        magnitude = self.moment_am2 * np.exp(self.moment_log_sd * _normals(u[:, 9], u[:, 10]))
        has_fer = u[:, 11] < self.ferrous_prob
        fer_pos = np.stack(
            [
                cell[:, 0] + u[:, 12] * c,
                cell[:, 1] + u[:, 13] * c,
                self.ferrous_height_m[0] + u[:, 14] * np.ptp(self.ferrous_height_m),
            ],
            -1,
        )
        fer_radius = np.where(has_fer, self.ferrous_radius_m[0] + u[:, 15] * np.ptp(self.ferrous_radius_m), 0.0)
        return {
            "cell_xy": cell + 0.5 * c,
            "dip_pos": dip_pos,
            "dip_moment": direction * magnitude[:, None],
            "fer_pos": fer_pos,
            "fer_radius": fer_radius,
        }

    def _taper(self, rho: np.ndarray) -> np.ndarray:
        x = np.clip((rho - (self.cutoff_m - self.taper_m)) / self.taper_m, 0.0, 1.0)
        return 0.5 * (1.0 + np.cos(np.pi * x))

    def field(self, pos: np.ndarray, t_s: np.ndarray, earth: np.ndarray) -> np.ndarray:
        """Disturbance field [N, S, 3] µT at positions pos [N, S, 3] m (time-independent).

        Works in chunks of consecutive rows (nearby positions share their sources).
        """
        pos = np.asarray(pos, dtype=float)
        out = np.zeros_like(pos)
        flat_out = out.reshape(-1, 3)
        flat = pos.reshape(-1, 3)
        for a in range(0, flat.shape[0], self.chunk):
            p = flat[a : a + self.chunk]
            src = self.sources_in(p[:, :2].min(0), p[:, :2].max(0))
            rho = np.linalg.norm(p[:, None, :2] - src["cell_xy"][None], axis=-1)  # [n, C]
            keep = np.any(rho < self.cutoff_m, axis=0)
            w = self._taper(rho[:, keep])[..., None]
            b = np.sum(w * dipole_field(p[:, None] - src["dip_pos"][None, keep], src["dip_moment"][None, keep]), 1)
            fer = keep & (src["fer_radius"] > 0)
            if np.any(fer):
                wf = self._taper(rho[:, fer])[..., None]
                r = p[:, None] - src["fer_pos"][None, fer]
                fr = src["fer_radius"][None, fer]
                b += np.sum(wf * induced_sphere_field(r, fr, earth, self.ferrous_clearance_m), 1)
            flat_out[a : a + self.chunk] = b
        return out


# --- experiment 4: ferrous block and magnet brought close to a sensor at rest ---------------------------


@dataclass(frozen=True)
class ApproachEvent:
    """An object brought close to one sensor and taken away again (thesis §4.6 experiment 4).

    kind: 'ferrous' (soft iron: permeable sphere of radius ``size``, m) or 'magnet' (hard iron: dipole of
    moment ``size`` A·m² along ``moment_dir``); sensor: index of the sensor approached; t_center_s,
    duration_s: the approach is a raised-cosine in time; closest_m: distance from the sensor at the
    peak; far_m: distance at the start and end; direction: unit [3] ENU from the sensor to the object.
    The object's path is anchored at the sensor's position at t_center_s.
    """

    kind: str
    sensor: int
    t_center_s: float
    duration_s: float
    closest_m: float
    size: float
    direction: tuple[float, float, float]
    moment_dir: tuple[float, float, float] = (0.0, 0.0, 1.0)
    far_m: float = 2.0
    static = False

    def distance(self, t_s: np.ndarray) -> np.ndarray:
        """Object-to-anchor distance [N] m; inf outside the event's window."""
        x = (np.asarray(t_s, dtype=float) - self.t_center_s) / self.duration_s
        bump = np.where(np.abs(x) <= 0.5, 0.5 * (1.0 + np.cos(2.0 * np.pi * x)), 0.0)
        d = self.far_m - (self.far_m - self.closest_m) * bump
        return np.where(np.abs(x) <= 0.5, d, np.inf)

    def field(self, pos: np.ndarray, t_s: np.ndarray, earth: np.ndarray) -> np.ndarray:
        """Disturbance [N, S, 3] µT at every sensor position pos [N, S, 3] m."""
        t_s = np.asarray(t_s, dtype=float)
        out = np.zeros_like(pos, dtype=float)
        d = self.distance(t_s)
        active = np.isfinite(d)
        if not np.any(active):
            return out
        k = int(np.argmin(np.abs(t_s - self.t_center_s)))
        anchor = pos[k, self.sensor]
        obj = anchor[None] + d[active, None] * np.asarray(self.direction, dtype=float)[None]  # [n, 3]
        r = pos[active] - obj[:, None]
        if self.kind == "magnet":
            m = self.size * np.asarray(self.moment_dir, dtype=float)
            out[active] = dipole_field(r, m[None, None])
        elif self.kind == "ferrous":
            out[active] = induced_sphere_field(r, np.full(r.shape[:-1], self.size), earth)
        else:
            raise ValueError(f"approach event kind must be 'ferrous' or 'magnet', not '{self.kind}'")
        return out

    def to_json(self) -> dict:
        return asdict(self)


#: Equal-volume sphere radius of the thesis' 5 cm × 5 cm × 5 cm ferrous block (m).
FERROUS_BLOCK_RADIUS_M = 0.05 * (3.0 / (4.0 * np.pi)) ** (1.0 / 3.0)
#: Moment of a stack of small NdFeB magnets (A·m²): ~1 cm³ at Br ≈ 1.3 T.
MAGNET_STACK_AM2 = 1.0


def experiment4_events(
    duration_s: float,
    n_sensors: int,
    seed: int,
    peak_ut: tuple[float, float] = (100.0, 500.0),
    ferrous_closest_m: tuple[float, float] = (0.06, 0.10),
) -> list[ApproachEvent]:
    """Alternating ferrous-block and magnet approaches spread over the recording, cycling through sensors.

    One event every ~5 s (at least 2, at most 2 per sensor), each lasting ≤ 3 s; a magnet's closest
    distance is set so its peak field at the sensor is uniform in peak_ut (µT); a ferrous block comes
    to a distance uniform in ferrous_closest_m (m, centre to sensor).
    """
    rng = np.random.default_rng([seed & 0xFFFFFFFF, 4])
    n = int(min(max(2, duration_s // 5.0), 2 * n_sensors))
    spacing = duration_s / n
    events = []
    for e in range(n):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        moment_dir = rng.normal(size=3)
        moment_dir /= np.linalg.norm(moment_dir)
        sensor = (e // 2) % n_sensors
        common = dict(sensor=sensor, t_center_s=(e + 0.5) * spacing, duration_s=min(3.0, 0.6 * spacing))
        if e % 2 == 0:
            events.append(
                ApproachEvent(
                    kind="ferrous",
                    closest_m=float(rng.uniform(*ferrous_closest_m)),
                    size=float(FERROUS_BLOCK_RADIUS_M),
                    direction=tuple(direction),
                    **common,
                )
            )
        else:
            # |3 r̂(r̂·m̂) − m̂| with r̂ pointing from the magnet to the sensor (= −direction).
            geom = np.linalg.norm(3.0 * direction * np.dot(direction, moment_dir) - moment_dir)
            peak = rng.uniform(*peak_ut)
            closest = (MU0_4PI * MAGNET_STACK_AM2 * geom / peak) ** (1.0 / 3.0)
            events.append(
                ApproachEvent(
                    kind="magnet",
                    closest_m=float(closest),
                    size=MAGNET_STACK_AM2,
                    direction=tuple(direction),
                    moment_dir=tuple(moment_dir),
                    **common,
                )
            )
    return events


@dataclass
class MagneticEnvironment:
    """Earth field plus disturbance sources; ``field`` gives the total local field at the sensors."""

    name: str
    earth: EarthField = field(default_factory=EarthField)
    sources: Sequence = ()

    def field(self, pos: np.ndarray, t_s: np.ndarray, static_rate_hz: float | None = 200.0) -> np.ndarray:
        """Total field [N, S, 3] µT (ENU) at positions pos [N, S, 3] m along a path sampled at times t_s [N] s.

        static_rate_hz: time-independent sources are evaluated on every k-th sample (k chosen so their
        rate is ≤ static_rate_hz) and interpolated with a cubic spline in time. A sensor moving at 5 m/s
        advances 2.5 cm between 200 Hz samples, against ≥ 0.3 m over which an indoor field varies, so the
        spline error is ~(2.5/30)⁴ of the disturbance (< 0.01 µT). None: evaluate every sample.
        """
        pos = np.asarray(pos, dtype=float)
        t_s = np.asarray(t_s, dtype=float)
        e = self.earth.vector
        b = np.broadcast_to(e, pos.shape).copy()
        n = pos.shape[0]
        for src in self.sources:
            step = 1
            if getattr(src, "static", False) and static_rate_hz and n > 8:
                rate = (n - 1) / max(t_s[-1] - t_s[0], 1e-12)
                step = max(1, int(np.floor(rate / static_rate_hz)))
            if step == 1:
                b += src.field(pos, t_s, e)
                continue
            idx = np.unique(np.r_[np.arange(0, n, step), n - 1])
            coarse = src.field(pos[idx], t_s[idx], e)
            b += CubicSpline(t_s[idx], coarse, axis=0)(t_s)
        return b

    def to_json(self) -> dict:
        out = {"name": self.name, "earth": asdict(self.earth), "earth_vector_ut": self.earth.vector.tolist()}
        out["sources"] = [
            {"type": type(s).__name__, **(s.to_json() if hasattr(s, "to_json") else asdict(s))} for s in self.sources
        ]
        return out


def floor_mesh(seed: int = 0) -> IndoorField:
    """Reinforcement mesh just under the floor surface: what sensors on shanks and feet see.

    A dipole per 0.4 m cell, 5–15 cm deep, 0.7 A·m² (log-σ 0.6), no furniture. It adds < 1.5 µT at the
    pelvis (~1 m) but makes the field at 5–25 cm vary along the leg and along the walk: on the
    lower-body walk (fusion_synthetic ``lower_body_walk``, with the building field of
    :class:`IndoorField` on top, seed 0) the feet and ankles see 0.61–1.90× the Earth's norm, a
    horizontal direction 23–180° (max per sensor) from the pelvis' and, at moments, reversed. Chosen to reproduce what a
    real nine-sensor lower-body recording showed (docs/simulation.md, §5); its own cell hash
    (seed + 7919) keeps it independent of the building's sources.
    """
    return IndoorField(
        seed=seed + 7919,
        cell_m=0.4,
        depth_m=(0.05, 0.15),
        moment_am2=0.7,
        ferrous_prob=0.0,
        cutoff_m=1.5,
        taper_m=0.5,
    )


ENVIRONMENTS = ("homogeneous", "indoor", "magnet", "indoor+magnet", "floor", "floor+magnet")


def make_environment(
    name: str,
    duration_s: float,
    n_sensors: int,
    seed: int = 0,
    earth: EarthField | None = None,
    events: Sequence[ApproachEvent] | None = None,
) -> MagneticEnvironment:
    """The named environment ('homogeneous', 'indoor', 'magnet', 'indoor+magnet', 'floor', 'floor+magnet'),
    deterministic by seed. 'floor' is 'indoor' plus the reinforcement mesh under the floor
    (:func:`floor_mesh`): the field the sensors near the floor see.

    events: approach events for the magnet part (default: :func:`experiment4_events`).
    """
    earth = earth or EarthField()
    parts = [p.strip() for p in str(name).lower().split("+") if p.strip()]
    bad = [p for p in parts if p not in ("homogeneous", "indoor", "magnet", "floor")]
    if not parts or bad:
        raise ValueError(f"unknown magnetic environment '{name}' (choose one of: {', '.join(ENVIRONMENTS)})")
    sources: list = []
    if "indoor" in parts or "floor" in parts:
        sources.append(IndoorField(seed=seed))
    if "floor" in parts:
        sources.append(floor_mesh(seed))
    if "magnet" in parts:
        sources.extend(events if events is not None else experiment4_events(duration_s, n_sensors, seed))
    return MagneticEnvironment(name="+".join(parts), earth=earth, sources=tuple(sources))
