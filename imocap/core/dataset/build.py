"""Build pose-training sequence sets from real mocap and procedural motion (``imocap data build``).

Each sequence is a Motion at 60 Hz on our body, with the six sensors' orientations
synthesised by forward kinematics (thesis §7.4.1: sensor-to-segment alignment is the site's
mounting; the orientations stand in for a fusion filter's output) and an augmented copy of them.

Motion augmentations (train and val only): retargeting to a random stature, left/right
mirroring, time warping (playback speed 0.5–2×) and a random heading. Sensor augmentations
(every split): yaw drift, magnetic interference and orientation noise
(:mod:`imocap.core.dataset.augment`). Everything is deterministic by ``seed``; each clip draws
from its own generator seeded by (seed, clip path, variant), so adding a clip changes no other.

Output per split, ``<out>/<split>.npz``:

| key | shape | meaning |
|---|---|---|
| ``joint_rotvec`` | float32 [N, 24, 3] | rad, SMPL parent-relative exp-maps (the target) |
| ``q_world_from_sensor`` | float32 [N, 6, 4] | ideal sensor orientations, ENU |
| ``q_world_from_sensor_aug`` | float32 [N, 6, 4] | the same after sensor augmentation |
| ``yaw_error`` | float32 [N, 6] | rad, injected magnetic-interference yaw |
| ``seq_start``, ``seq_len`` | int64 [K] | frame range of each sequence in the arrays above |
| ``seq_name``, ``seq_source`` | str [K] | clip or generator, and its data set |
| ``sensors`` | str [6] | sensor names |

and ``<out>/manifest.json`` with the configuration, sources, licences and minutes per split.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from imocap.core import rotations as rot
from imocap.core.body.kinematics import motion_kinematics
from imocap.core.body.motion import Q_ENU_FROM_SMPL, Motion
from imocap.core.body.sites import DEFAULT_SITES, sensor_poses
from imocap.core.dataset.augment import SensorAugmentParams, augment_sensor_orientations, rotate_heading

SPLITS = ("train", "val", "test")
RATE_HZ = 60.0

Progress = Callable[[int, int, str], None]


@dataclass(frozen=True)
class BuildConfig:
    """What to build.

    seed: master seed; variants: augmented motion variants per real clip in train/val (besides the
    original); mirror: mirror every other variant; time_warp: (min, max) playback speed factor;
    height_m: (min, max) stature of the retargeted body (m); procedural_minutes: minutes of
    procedural ``mixed`` sessions added per split; procedural_chunk_s: length of one such session
    (s); limit: at most this many real clips per split (None: all; for quick builds);
    sensor: sizes of the sensor augmentations; prune_invalid: cut out frames whose predicted joints
    the joint-limit discriminators judge invalid (:mod:`imocap.core.dataset.prune`).
    """

    seed: int = 0
    variants: int = 1
    mirror: bool = True
    time_warp: tuple[float, float] = (0.5, 2.0)
    height_m: tuple[float, float] = (1.55, 1.90)
    procedural_minutes: dict[str, float] = field(default_factory=lambda: {"train": 10.0, "val": 2.0, "test": 0.0})
    procedural_chunk_s: float = 60.0
    limit: int | None = None
    sensor: SensorAugmentParams = SensorAugmentParams()
    prune_invalid: bool = False


@dataclass
class Sequence:
    """One built sequence: the motion, its ideal and augmented sensor orientations."""

    motion: Motion
    q_world_from_sensor: np.ndarray  # [T, 6, 4]
    q_aug: np.ndarray  # [T, 6, 4]
    yaw_error: np.ndarray  # [T, 6] rad
    source: str  # data set (cmu_amc, hdm05, ...) or "procedural"
    licence: str


def _rng(seed: int, *parts: object) -> np.random.Generator:
    digest = hashlib.sha256(repr((seed, *parts)).encode()).digest()
    return np.random.default_rng(int.from_bytes(digest[:8], "little"))


def sensor_orientations(motion: Motion, sites=DEFAULT_SITES) -> np.ndarray:
    """[T, S, 4] q_world_from_sensor (ENU) of a motion's sensors by forward kinematics."""
    q_joint, pos = motion_kinematics(motion)
    q_smpl_from_sensor, _ = sensor_poses(q_joint, pos, motion.offsets, sites)
    return rot.normalize(rot.mul(Q_ENU_FROM_SMPL, q_smpl_from_sensor))


def time_warp(motion: Motion, speed: float) -> Motion:
    """The motion played ``speed`` times faster, resampled back to its own rate."""
    from imocap.core.mocap import resample_motion

    return resample_motion(replace(motion, rate_hz=motion.rate_hz * speed), motion.rate_hz)


def motion_variants(motion: Motion, config: BuildConfig, key: str) -> Iterator[Motion]:
    """The original (heading randomised) and ``config.variants`` augmented copies of a motion."""
    from imocap.core.mocap import mirror_motion, retarget

    rng = _rng(config.seed, key, "heading")
    yield rotate_heading(motion, rng.uniform(-np.pi, np.pi))
    for v in range(config.variants):
        r = _rng(config.seed, key, v)
        m = retarget(motion, height_m=r.uniform(*config.height_m))
        if config.mirror and v % 2 == 0:
            m = mirror_motion(m)
        m = time_warp(m, float(np.exp(r.uniform(*np.log(config.time_warp)))))
        yield replace(rotate_heading(m, r.uniform(-np.pi, np.pi)), name=f"{motion.name}#v{v}")


def make_sequence(motion: Motion, config: BuildConfig, key: str, source: str, licence: str) -> Sequence:
    """Sensor orientations and their augmented copy for one (already augmented) motion."""
    q = sensor_orientations(motion)
    q_aug, yaw = augment_sensor_orientations(q, motion.rate_hz, config.sensor, _rng(config.seed, key, "sensor"))
    return Sequence(motion, q, q_aug, yaw, source, licence)


def real_sequences(split: str, config: BuildConfig, progress: Progress | None = None) -> Iterator[Sequence]:
    """Sequences from the shared mocap clips of ``split`` (no motion augmentation for test)."""
    from imocap.core.mocap import catalog, load_motion

    try:
        clips = catalog(split=split)[: config.limit]
    except FileNotFoundError:
        return  # no shared data on this machine: procedural sequences only (the manifest says so)
    for i, clip in enumerate(clips):
        if progress:
            progress(i, len(clips), clip.rel)
        motion = load_motion(clip.path(), rate_hz=RATE_HZ)
        motions = [motion] if split == "test" else motion_variants(motion, config, clip.rel)
        for k, m in enumerate(motions):
            yield make_sequence(m, config, f"{clip.rel}/{k}", clip.dataset, clip.licence)
    if progress:
        progress(len(clips), len(clips), f"{split}: {len(clips)} clips")


def procedural_sequences(split: str, config: BuildConfig) -> Iterator[Sequence]:
    """Random ``mixed`` procedural sessions, ``procedural_minutes[split]`` in all, seeds disjoint per split."""
    from imocap.core import motion as procedural

    minutes = config.procedural_minutes.get(split, 0.0)
    n = int(np.ceil(minutes * 60.0 / config.procedural_chunk_s)) if minutes > 0 else 0
    for k in range(n):
        seed = int(_rng(config.seed, split, "procedural", k).integers(2**31))
        m = procedural.generate("mixed", config.procedural_chunk_s, rate_hz=RATE_HZ, seed=seed)
        yield make_sequence(m, config, f"procedural/{split}/{k}", "procedural", "Apache-2.0 (generated by imocap)")


def write_split(path: Path, sequences: list[Sequence]) -> dict:
    """Concatenate sequences into one npz; returns the split's manifest entry."""
    lens = np.array([s.motion.n_frames for s in sequences], dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(lens)[:-1]]).astype(np.int64) if len(lens) else lens

    def cat(get, shape):
        return np.concatenate([get(s) for s in sequences]).astype(np.float32) if sequences else np.zeros(shape)

    np.savez_compressed(
        path,
        joint_rotvec=cat(lambda s: s.motion.joint_rotvec, (0, 24, 3)),
        q_world_from_sensor=cat(lambda s: s.q_world_from_sensor, (0, 6, 4)),
        q_world_from_sensor_aug=cat(lambda s: s.q_aug, (0, 6, 4)),
        yaw_error=cat(lambda s: s.yaw_error, (0, 6)),
        seq_start=starts,
        seq_len=lens,
        seq_name=np.array([s.motion.name for s in sequences]),
        seq_source=np.array([s.source for s in sequences]),
        sensors=np.array([s.name for s in DEFAULT_SITES]),
    )
    sources: dict[str, float] = {}
    for s in sequences:
        sources[s.source] = sources.get(s.source, 0.0) + s.motion.duration_s / 60.0
    return {
        "licences": {s.source: s.licence for s in sequences},
        "file": path.name,
        "sequences": len(sequences),
        "minutes": float(lens.sum() / RATE_HZ / 60.0),
        "minutes_by_source": sources,
    }


def _real_data_found() -> bool:
    from imocap.core.mocap.datasets import mocap_dir

    return (mocap_dir() / "MANIFEST.tsv").exists()


def build(
    out: str | Path, config: BuildConfig = BuildConfig(), splits=SPLITS, progress: Progress | None = None
) -> dict:
    """Build every split into ``out``; returns (and writes) the manifest."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    manifest = {"config": asdict(config), "rate_hz": RATE_HZ, "real_data": _real_data_found(), "splits": {}}
    for split in splits:
        if split not in SPLITS:
            raise ValueError(f"unknown split '{split}' (known: {', '.join(SPLITS)})")
        seqs = list(real_sequences(split, config, progress)) + list(procedural_sequences(split, config))
        pruned = None
        if config.prune_invalid:
            from imocap.core.dataset.prune import nets_judge, prune_sequences

            seqs, pruned = prune_sequences(seqs, nets_judge())
        manifest["splits"][split] = write_split(out / f"{split}.npz", seqs)
        if pruned is not None:
            manifest["splits"][split]["pruned"] = pruned
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2))
    return manifest
