"""Calibration accuracy: mountings recovered by the static and functional calibrations (issue 15).

Per seed (0–4 by default): the §5.5.1 sequence (3 s I-pose, leg, arm swings, trunk bends; 24 s at 60 Hz)
of a random subject, six sensors mounted with random rotations of 15–30°, heading random.

- ``noiseless``: the true sensor orientations. Static: the tilt error (the observable part, deg) and
  the full error (includes the pelvis strap's turn about vertical, common to all sensors); functional:
  the full mounting error, with earth heading offsets of ±5° per sensor injected.
- ``sensor errors``: the simulator's default errors, EKF#2 with the switch-on calibration, the same
  injected heading offsets, the I-pose's first second left out (the filter starts there); functional
  mounting error and the median root-relative segment error over the sequence (deg).
- ``sloppy I-pose``: noiseless, but the I-pose held with the arms, trunk and head up to 10° off
  (uniform per channel); mounting errors (what a sloppy I-pose costs).

    imocap bench anatomy-calibration [--seeds 5]
"""

from __future__ import annotations

import numpy as np

from imocap.core import rotations as rot
from imocap.core.anatomy import reference as ref
from imocap.core.anatomy.calibration import calibrate_functional, calibrate_static
from imocap.core.body.sites import DEFAULT_SITES
from imocap.core.motion import generate
from imocap.core.motion.functional import arm_swing, leg_swing
from imocap.core.motion.session import concatenate
from imocap.core.motion.standing import i_pose, planted_motion
from imocap.core.motion.subject import Subject
from imocap.core.motion.upper_body import trunk_bend

RATE_HZ = 60.0
SECONDS = 24.0
SLOPPY = ("shoulder_flexion", "shoulder_abduction", "elbow_flexion", "forearm_pronation")


def _sloppy_sequence(subject: Subject, rng: np.random.Generator, max_deg: float = 10.0):
    d = np.pi / 180
    n = int(2.0 * RATE_HZ)
    ch = {f"{s}_{c}": np.full(n, rng.uniform(-max_deg, max_deg) * d) for s in ("left", "right") for c in SLOPPY}
    for c in ("left_elbow_flexion", "right_elbow_flexion"):
        ch[c] = np.abs(ch[c])
    for c in ("trunk_flexion", "trunk_lateral", "head_flexion", "head_rotation"):
        ch[c] = np.full(n, rng.uniform(-max_deg, max_deg) * d)
    moving = SECONDS - 4.0
    parts = [
        planted_motion("i_pose", subject, RATE_HZ, ch, n, meta={"static": True}),
        leg_swing(subject, 0.22 * moving, RATE_HZ, rng, side="left"),
        leg_swing(subject, 0.22 * moving, RATE_HZ, rng, side="right"),
        arm_swing(subject, 0.16 * moving, RATE_HZ, rng, side="left"),
        arm_swing(subject, 0.16 * moving, RATE_HZ, rng, side="right"),
        trunk_bend(subject, 0.24 * moving, RATE_HZ, rng, direction="forward", amplitude_deg=60.0),
        i_pose(subject, 2.0, RATE_HZ, rng),
    ]
    parts[-2].name = "trunk_flexion"
    return concatenate(parts, name="sloppy_functional_calibration")


def _one(seed: int) -> dict:
    from imocap.bench.fusion_synthetic import switch_on_calibration
    from imocap.core.fusion.run import run_recording
    from imocap.core.sim.pipeline import synthesize_recording

    rng = np.random.default_rng(seed)
    ax = rng.normal(size=(6, 3))
    ax /= np.linalg.norm(ax, axis=1, keepdims=True)
    mounts = rot.from_rotvec(ax * np.deg2rad(rng.uniform(15.0, 30.0, (6, 1))))
    sites = tuple(s.mounted(q_segment_from_sensor=m) for s, m in zip(DEFAULT_SITES, mounts, strict=True))
    heading = float(rng.uniform(-180, 180))
    delta = np.deg2rad(rng.uniform(-5, 5, 6))
    delta[-1] = 0.0
    off = ref.heading_rotation(delta)
    m = generate("functional_calibration", SECONDS, rate_hz=RATE_HZ, seed=seed, static_s=3.0)
    subj = Subject(**m.meta["subject"])
    seg = m.meta["segments"]
    a, b = seg[0]["start"], seg[0]["stop"]
    out = {}

    rec = synthesize_recording(
        m, None, RATE_HZ, seed=seed, errors=False, joint_truth=False, sites=sites, heading_deg=heading
    )
    q = rec.q_world_from_sensor
    cal = calibrate_static(q[a:b], rec.sensors, t_ns=rec.t_ns[a:b], subject=subj)
    v = rot.rotate(rot.conj(cal.q_reference_segment), ref.UP_SMPL)
    E = rot.mul(cal.q_segment_from_sensor, rot.conj(mounts))
    out["static_tilt"] = np.rad2deg(np.arccos(np.clip(np.sum(rot.rotate(E, v) * v, -1), -1, 1)))
    out["static_full"] = np.rad2deg(rot.angle_between(cal.q_segment_from_sensor, mounts))
    q_seen = rot.mul(rot.conj(off)[None], q)
    calf = calibrate_functional(q_seen, rec.sensors, seg, t_ns=rec.t_ns, subject=subj)
    out["functional"] = np.rad2deg(rot.angle_between(calf.q_segment_from_sensor, mounts))
    out["functional_offset"] = np.rad2deg(rot.angle_between(calf.q_world_from_earth, off))

    recn = synthesize_recording(m, None, RATE_HZ, seed=seed, joint_truth=False, sites=sites, heading_deg=heading)
    fused = run_recording(recn, calibration=switch_on_calibration(recn))
    qn = rot.mul(rot.conj(off)[None], fused.q_world_from_sensor)
    # the filter starts from scratch at t = 0: leave its first second out of the I-pose
    win = {w["name"]: (w["start"], w["stop"]) for w in reversed(seg)}
    win["i_pose"] = (seg[0]["start"] + int(RATE_HZ), seg[0]["stop"])
    caln = calibrate_functional(qn, recn.sensors, win, t_ns=recn.t_ns, subject=subj)
    out["noisy_functional"] = np.rad2deg(rot.angle_between(caln.q_segment_from_sensor, mounts))
    est = caln.apply(qn)
    tru = recn.extras["truth_q_world_from_segment"]
    rel = rot.mul(rot.conj(est[:, -1:]), est)
    rel_t = rot.mul(rot.conj(tru[:, -1:]), tru)
    out["noisy_root_relative_median"] = np.median(np.rad2deg(rot.angle_between(rel, rel_t)), axis=0)  # pelvis: 0

    ms = _sloppy_sequence(subj, np.random.default_rng(1000 + seed))
    recs = synthesize_recording(
        ms, None, RATE_HZ, seed=seed, errors=False, joint_truth=False, sites=sites, heading_deg=heading
    )
    sa, sb = ms.meta["segments"][0]["start"], ms.meta["segments"][0]["stop"]
    cals = calibrate_static(recs.q_world_from_sensor[sa:sb], recs.sensors, t_ns=recs.t_ns[sa:sb], subject=subj)
    out["sloppy_static_tilt"] = np.rad2deg(
        np.arccos(np.clip(np.sum(rot.rotate(rot.mul(cals.q_segment_from_sensor, rot.conj(mounts)), v) * v, -1), -1, 1))
    )
    calsf = calibrate_functional(
        recs.q_world_from_sensor, recs.sensors, ms.meta["segments"], t_ns=recs.t_ns, subject=subj
    )
    out["sloppy_functional"] = np.rad2deg(rot.angle_between(calsf.q_segment_from_sensor, mounts))
    return out


def main(seeds: int = 5) -> dict:
    rows = [_one(s) for s in range(seeds)]
    keys = rows[0].keys()
    res = {k: np.stack([r[k] for r in rows]) for k in keys}  # [seeds, 6]
    names = [s.name for s in DEFAULT_SITES]
    print(f"Mounting errors over {seeds} seeds (deg; median / max over seeds), sensors: {', '.join(names)}\n")
    print("| case | " + " | ".join(names) + " | all: median / max |")
    print("|---|" + "---|" * (len(names) + 1))
    labels = {
        "static_tilt": "noiseless, static, tilt",
        "static_full": "noiseless, static, full (pelvis turn shared)",
        "functional": "noiseless, functional, full",
        "functional_offset": "noiseless, functional, earth offset",
        "noisy_functional": "sensor errors + EKF#2, functional, full",
        "noisy_root_relative_median": "sensor errors + EKF#2, root-relative segment error (median)",
        "sloppy_static_tilt": "sloppy I-pose (≤10°), static, tilt",
        "sloppy_functional": "sloppy I-pose (≤10°), functional, full",
    }
    for k in keys:
        v = res[k]
        cells = " | ".join(f"{np.median(v[:, i]):.2f} / {v[:, i].max():.2f}" for i in range(v.shape[1]))
        print(f"| {labels[k]} | {cells} | {np.median(v):.2f} / {v.max():.2f} |")
    return {k: v.tolist() for k, v in res.items()}
