"""Initial convergence of EKF#2 when a sensor starts moving before it has converged, VQF 9D as the peer.

Signals: the project's simulator (imocap.core.sim.synthesize_recording). Each recording is one
subject with the six default sensor sites, each mounted at a rotation drawn uniformly over SO(3)
(so every sensor's initial orientation is uniform over SO(3)), at a random heading, standing still
for ``start`` seconds and then moving. Two motion families: ``procedural`` (one of MOTION_KINDS
from imocap.core.motion; these generators start from a still neutral stance and ramp up, so the
first second is gentle) and ``abrupt`` (:func:`abrupt_motion`: every limb swinging and the body
walking at full speed 0.3 s after the onset). ``--errors ideal`` gives error-free signals with
exact time stamps; ``--errors default`` the simulator's default sensor errors (ICM-20602 +
MMC3416), calibrated with the switch-on calibration the fusion-synthetic bench uses (true S,
biases at t = 0), so drift, noise, quantisation and timing errors remain. All sensors of one
configuration run as S sensors in one ``run_block`` call from ``Ekf2State.initial`` (identity);
VQF 9D runs per sensor with its default parameters.

Metrics per configuration, over all sensors: total error 2·acos|w| of q_est ⊗ q_true⁻¹
(imocap.core.fusion.metrics, ENU truth); the fraction of sensors above 5° and 20° at t = 5 s and
t = 20 s; the first time below 2° and the settling time (first t from which the error stays below
2° for 1 s; "never" counts as infinite in the median); how long the CONVERGING flag stays on from
the start, how many reached ``converge_max_s`` instead, and the error when it went off; the error
of the magnetic reference's dip at t = 8 s against the simulated field's (64.6°) and how many
sensors had their heading from the gyroscope alone for more than 90 % of 2–20 s. A pooled table
over all configurations of each family ends the output.

    .venv/bin/python bench/converge_probe.py                     # 10 recordings × 6 sensors per cell
    .venv/bin/python bench/converge_probe.py --candidate floor05:converge_floor=0.05 --broad
    .venv/bin/python bench/converge_probe.py --trace 3 --starts 0 --rates 100 --errors default

``--candidate NAME:field=value[,field=value]`` adds an EKF#2 run with ``Ekf2Params`` changed
(repeatable); ``--engine NAME=file.py`` adds a run of that file's ``run_block`` (a patched scratch
copy of imocap/core/fusion/ekf2.py, to try an algorithmic change without touching the package);
``--broad`` also runs EKF#2 default and each candidate on the shared BROAD trials (same metric as
``imocap bench fusion-broad``: mean of per-trial RMSE over movement samples), as a do-no-harm
check. ``--trace K`` prints the sample-by-sample story of sensor K of the first configuration
(readable reference filter, instrumented), to see which update drives the error.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
from sim_stats import LIMBS  # the same whole-body motion as bench/sim_stats.py

from imocap.core import rotations as rot
from imocap.core.body.sites import DEFAULT_SITES
from imocap.core.fusion.ekf2 import run_block
from imocap.core.fusion.flags import Flag
from imocap.core.fusion.metrics import error_angles
from imocap.core.fusion.params import DEFAULT, Ekf2Params
from imocap.core.fusion.state import Ekf2State

MOTION_KINDS = (
    "walk",
    "arm_raise",
    "squat",
    "trunk_bend",
    "lunge",
    "arm_swing",
    "leg_swing",
    "sit_to_stand",
    "arm_abduction",
    "head_turn",
)
GRAVITY = 9.81


def uniform_quaternions(rng: np.random.Generator, n: int) -> np.ndarray:
    """[n, 4] rotations uniform over SO(3) (normalised 4-D Gaussians)."""
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def abrupt_motion(start_s: float, seconds: float, rng: np.random.Generator, rate_hz: float = 60.0, ramp_s: float = 0.3):
    """Whole body moving at once from ``start_s`` (standing still before): bench/sim_stats.py's analytic motion.

    Limbs swing at 0.4–1.3 Hz (amplitude 0.3–0.8 rad, times a factor drawn from [0.6, 1]), the pelvis
    rocks and turns and walks forward at 1.2 m/s. Every angle is env(τ)·a·sin(2π f τ), τ = t − start,
    with env a minimum-jerk rise over ``ramp_s``, and the forward speed is 1.2·env(τ) m/s: full speed
    0.3 s after the onset, with bounded accelerations (a step in rate or speed would be a jolt).
    """
    from imocap.core.body.joints import JOINT_INDEX
    from imocap.core.body.motion import Motion
    from imocap.core.body.skeleton import pelvis_height, rest_offsets
    from imocap.core.motion.profiles import min_jerk

    n = int(round(seconds * rate_hz)) + 2
    t = np.maximum(np.arange(n) / rate_hz - start_s, 0.0)
    env = min_jerk(t / ramp_s)
    k = rng.uniform(0.6, 1.0)
    fk = rng.uniform(0.8, 1.2, size=8)
    rv = np.zeros((n, 24, 3))
    rv[:, 0] = env[:, None] * np.stack(
        [0.2 * k * np.sin(2 * np.pi * 0.5 * fk[7] * t), 0.05 * t, 0.1 * k * np.sin(2 * np.pi * 0.3 * t)], -1
    )
    for i, (j, a, f) in enumerate(LIMBS):
        rv[:, JOINT_INDEX[j], 0] = env * k * a * np.sin(2 * np.pi * f * fk[i] * t)
    forward = 1.2 * np.concatenate([[0.0], np.cumsum(env[:-1])]) / rate_hz
    root = np.stack([0 * t, pelvis_height() + 0.02 * env * np.sin(2 * np.pi * 2 * t), forward], -1)
    return Motion("abrupt", rate_hz, rv, root, rest_offsets())


def make_signals(
    start_s: float, rate: float, errors: str, n_rec: int, seconds: float, family: str = "procedural", seed0: int = 0
) -> dict:
    """Calibrated gyr rad/s, acc m/s², mag µT [T, S, 3], t_ns [T, S], truth q [T, S, 4] (ENU), S = 6·n_rec.

    family: "procedural" (a MOTION_KINDS generator after ``start_s`` of standing; the generators start
    from a still neutral stance and ramp up) or "abrupt" (:func:`abrupt_motion`, full speed at once).
    """
    from imocap.bench.fusion_synthetic import switch_on_calibration
    from imocap.core.fusion.run import apply_calibration
    from imocap.core.motion import session
    from imocap.core.sim import synthesize_recording

    parts = {k: [] for k in ("gyr", "acc", "mag", "t_ns", "q")}
    kinds = []
    for r in range(n_rec):
        seed = seed0 + r
        rng = np.random.default_rng([seed, 7919])
        sites = [
            s.mounted(q_segment_from_sensor=m) for s, m in zip(DEFAULT_SITES, uniform_quaternions(rng, 6), strict=True)
        ]
        if family == "abrupt":
            kind = "abrupt"
            motion = abrupt_motion(start_s, seconds + 1.0, rng)
        else:
            kind = MOTION_KINDS[r % len(MOTION_KINDS)]
            segments = ([("rest", start_s)] if start_s > 0 else []) + [(kind, seconds - start_s + 1.0)]
            motion = session(segments, rate_hz=60.0, seed=seed)
        rec = synthesize_recording(
            motion,
            seconds,
            rate,
            seed=seed,
            errors=errors == "default",
            sites=sites,
            heading_deg=float(rng.uniform(0.0, 360.0)),
            joint_truth=False,
        )
        acc, gyr, mag = rec.acc, rec.gyr, rec.mag
        if errors == "default":
            acc, gyr, mag = apply_calibration(acc, gyr, mag, rec.sensors, switch_on_calibration(rec))
        parts["gyr"].append(gyr)
        parts["acc"].append(acc)
        parts["mag"].append(mag)
        parts["t_ns"].append(np.repeat(rec.t_ns[:, None], len(sites), axis=1))
        parts["q"].append(rec.q_world_from_sensor)
        kinds += [kind] * len(sites)
    out = {k: np.ascontiguousarray(np.concatenate(v, axis=1)) for k, v in parts.items()}
    out["kinds"] = kinds
    return out


def motion_intensity(sig: dict, rate: float, start_s: float) -> dict:
    """Median over sensors of mean |ω| (rad/s) and RMS body acceleration (m/s²) in the first second of motion."""
    a, b = int(round(start_s * rate)), int(round((start_s + 1.0) * rate))
    w = np.linalg.norm(sig["gyr"][a:b], axis=-1).mean(axis=0)
    a_world = rot.rotate(sig["q"][a:b], sig["acc"][a:b]) - np.array([0.0, 0.0, GRAVITY])
    acc_rms = np.sqrt(np.mean(np.sum(a_world**2, axis=-1), axis=0))
    return {"gyr_mean": float(np.median(w)), "acc_body_rms": float(np.median(acc_rms))}


def load_engine(path: Path):
    """The ``run_block`` of a module file with ekf2.py's interface (a patched scratch copy, to try a change)."""
    import importlib.util
    import sys

    spec = importlib.util.spec_from_file_location(Path(path).stem, path)  # numba's cache re-imports by this name
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod.run_block


def run_ekf2(sig: dict, rate: float, params: Ekf2Params, block=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """EKF#2 over all sensors in one state (two blocks: the state at 8 s gives the reference dip).

    Returns q [T, S, 4], flags [T, S], and the magnetic reference dip (rad) [S] at t = 8 s (NaN where
    the reference was not yet initialised).
    """
    T, S = sig["gyr"].shape[:2]
    k = int(round(8.0 * rate))
    st = Ekf2State.initial(S, rate, params)
    outs = []
    block = block or run_block
    for a, b in ((0, k), (k, T)):
        st, out = block(st, sig["gyr"][a:b], sig["acc"][a:b], sig["mag"][a:b], sig["t_ns"][a:b], params)
        outs.append(out)
        if a == 0:
            dip_ref = np.where(st.mr_ready > 0.5, st.mr_dip_ref, np.nan)
    q = np.concatenate([o["q_world_from_sensor"] for o in outs])
    return q, np.concatenate([o["flags"] for o in outs]), dip_ref


def run_vqf(sig: dict, rate: float) -> np.ndarray:
    from vqf import VQF

    qs = []
    for s in range(sig["gyr"].shape[1]):
        g, a, m = (np.ascontiguousarray(sig[k][:, s]) for k in ("gyr", "acc", "mag"))
        m = np.where(np.isfinite(m), m, 0.0)  # VQF skips an all-zero field sample
        qs.append(VQF(1.0 / rate).updateBatch(g, a, m)["quat9D"])
    return np.stack(qs, axis=1)


def settle_time(err_deg: np.ndarray, rate: float, below: float = 2.0, hold_s: float = 1.0) -> np.ndarray:
    """[S] first time (s) from which err [T, S] stays below ``below`` for ``hold_s``; inf if never."""
    T, S = err_deg.shape
    n = int(round(hold_s * rate))
    bad = np.concatenate([np.zeros((1, S)), np.cumsum(err_deg >= below, axis=0)])
    ok = (bad[n:] - bad[:-n]) == 0  # [T − n + 1, S]: window starting at k clean
    first = np.argmax(ok, axis=0).astype(float)
    first[~ok.any(axis=0)] = np.inf
    return first / rate


def metrics(
    q_est: np.ndarray,
    q_true: np.ndarray,
    rate: float,
    flags: np.ndarray | None,
    p: Ekf2Params,
    dip_ref: np.ndarray | None = None,
) -> dict:
    e = error_angles(q_est, q_true)
    tot, head, incl = (np.degrees(e[k]) for k in ("total", "heading", "inclination"))
    T = tot.shape[0]
    i5, i20 = int(round(5.0 * rate)), min(int(round(20.0 * rate)), T - 1)
    st = settle_time(tot, rate)
    below = tot < 2.0
    first = np.where(below.any(axis=0), np.argmax(below, axis=0) / rate, np.inf)
    m = {
        "gt5_at5": float(np.mean(tot[i5] > 5.0)),
        "gt20_at5": float(np.mean(tot[i5] > 20.0)),
        "gt5_at20": float(np.mean(tot[i20] > 5.0)),
        "gt20_at20": float(np.mean(tot[i20] > 20.0)),
        "first_below2_median_s": float(np.median(first)),
        "settle_median_s": float(np.median(st)),
        "never_settled": float(np.mean(~np.isfinite(st))),
        "median_at20": float(np.median(tot[i20])),
        "max_at20": float(np.max(tot[i20])),
        "heading_at20_of_gt5": [float(h) for h in head[i20][tot[i20] > 5.0]],
        "incl_at20_of_gt5": [float(v) for v in incl[i20][tot[i20] > 5.0]],
    }
    if flags is not None:
        conv = (flags & int(Flag.CONVERGING)) != 0
        first_off = np.where(conv.all(axis=0), T, np.argmax(~conv, axis=0))
        dur = first_off / rate
        forced = dur >= p.converge_max_s - 1.5 / rate
        k = np.minimum(first_off, T - 1)
        at_conv = tot[k, np.arange(tot.shape[1])]
        m.update(
            {
                "converging_median_s": float(np.median(dur)),
                "converging_max_s": float(np.max(dur)),
                "forced_by_max": float(np.mean(forced)),
                "err_at_converged_median": float(np.median(at_conv)),
                "err_at_converged_p90": float(np.percentile(at_conv, 90)),
                "converged_wrong_gt5": float(np.mean(at_conv > 5.0)),
            }
        )
        gyro_only = (flags[int(2 * rate) : i20 + 1] & int(Flag.HEADING_GYRO_ONLY)) != 0
        m["gyro_only_2_20_gt90"] = float(np.mean(gyro_only.mean(axis=0) > 0.9))
    if dip_ref is not None:  # the simulator's Earth field: dip 64.6° (pointing down)
        from imocap.core.sim import EarthField

        d = np.abs(np.degrees(dip_ref) + EarthField().dip_deg)
        m["dip_ref_err_median"] = float(np.nanmedian(d)) if np.isfinite(d).any() else float("nan")
        m["dip_ref_err_max"] = float(np.nanmax(d)) if np.isfinite(d).any() else float("nan")
        m["dip_ref_outside_gate"] = float(np.mean(d > np.degrees(p.mag_dip_gate)))  # NaN (not ready) counts as inside
        m["dip_ref_not_ready"] = float(np.mean(~np.isfinite(d)))
    return m


def parse_candidate(text: str) -> tuple[str, dict]:
    """'name:field=value,field=value' → (name, {field: typed value}) against Ekf2Params' field types."""
    name, _, body = text.partition(":")
    types = {f.name: type(getattr(DEFAULT, f.name)) for f in fields(Ekf2Params)}
    changes = {}
    for item in filter(None, body.split(",")):
        key, _, val = item.partition("=")
        if key not in types:
            raise SystemExit(f"--candidate {text}: unknown Ekf2Params field '{key}'")
        t = types[key]
        changes[key] = (val.lower() in ("1", "true", "yes")) if t is bool else t(float(val) if t is int else val)
    return name, changes


def broad_check(candidates: dict[str, Ekf2Params], blocks: dict | None = None) -> dict:
    """EKF#2 per candidate on BROAD: mean per-trial RMSE (deg) total/heading/inclination, overall and per group.

    Like ``imocap bench fusion-broad``: every trial from sample 0, nominal sample times, RMSE over movement.
    """
    from imocap.bench.broad import GROUP_ORDER, load_trials
    from imocap.core.fusion.metrics import rmse_deg

    trials = load_trials()
    out = {}
    for name, p in candidates.items():
        block = (blocks or {}).get(name, run_block)
        per = []
        for tr in trials:
            st = Ekf2State.initial(1, tr.rate_hz, p)
            _, o = block(st, tr.gyr[:, None], tr.acc[:, None], tr.mag[:, None], None, p)
            q = o["q_world_from_sensor"][:, 0]
            per.append((tr.report_group, tr.name, rmse_deg(q, tr.quat_gt, tr.movement)))
        out[name] = {
            "overall": {k: float(np.mean([r[k] for _, _, r in per])) for k in ("total", "heading", "inclination")},
            "groups": {
                g: float(np.mean([r["total"] for gg, _, r in per if gg == g]))
                for g in GROUP_ORDER
                if any(gg == g for gg, _, _ in per)
            },
            "trials": {n: r["total"] for _, n, r in per},
        }
    return out


def trace(sig: dict, rate: float, k: int, p: Ekf2Params, seconds: float = 8.0) -> None:
    """Sample-by-sample story of sensor k with the instrumented readable reference filter (every 0.1 s)."""
    import imocap.core.fusion.ekf2_reference as ref

    log: dict[str, list] = {"acc": [], "mag": []}
    acc_update0, heading_update0 = ref.acc_update, ref.heading_update

    def acc_update(P, z, r_var):
        d, Pa = acc_update0(P, z, r_var)
        log["acc"].append((float(np.linalg.norm(z)), float(r_var), float(P[0, 0]), float(np.linalg.norm(d))))
        return d, Pa

    def heading_update(P, z, H, r_var):
        d, Pm = heading_update0(P, z, H, r_var)
        log["mag"].append((float(z), float(r_var), float(H @ P @ H), float(np.linalg.norm(d))))
        return d, Pm

    ref.acc_update, ref.heading_update = acc_update, heading_update
    try:
        f = ref.Ekf2Reference(p, rate)
        n = min(int(seconds * rate), sig["gyr"].shape[0])
        print(f"trace: sensor {k} ({sig['kinds'][k]}), rate {rate} Hz; every 0.1 s:")
        print(
            "   t |  tot  head  incl (deg) | conv | acc: |z|°  √R°  √P°  |δ|° | mag: z°  √R°  √HPH° | |a|−g  "
            "gate  dip°  dip_ref°"
        )
        for i in range(n):
            log["acc"].clear()
            log["mag"].clear()
            q, P, _, fl = f.step(
                sig["gyr"][i, k], sig["acc"][i, k], sig["mag"][i, k], int(sig["t_ns"][i, k]) if i else None
            )
            if i % max(1, int(round(0.1 * rate))):
                continue
            e = error_angles(q, sig["q"][i, k])
            a = log["acc"][-1] if log["acc"] else (np.nan,) * 4
            m = log["mag"][-1] if log["mag"] else (np.nan,) * 4
            gate = "rej" if fl & int(Flag.HEADING_GYRO_ONLY) else "ok"
            d = np.degrees
            print(
                f"{i / rate:4.1f} | {d(e['total']):5.1f} {d(e['heading']):5.1f} {d(e['inclination']):5.1f}"
                f"      | {'C' if fl & int(Flag.CONVERGING) else '-'}    |"
                f" {d(a[0]):5.1f} {d(np.sqrt(a[1])):5.1f} {d(np.sqrt(a[2])):5.1f} {d(a[3]):5.2f} |"
                f" {d(m[0]):6.1f} {d(np.sqrt(m[1])):5.1f} {d(np.sqrt(m[2])):5.1f} |"
                f" {np.linalg.norm(sig['acc'][i, k]) - GRAVITY:5.2f}  {gate:4s} {d(f.mag_ref.last_dip):6.1f}"
                f" {d(f.mag_ref.dip_ref):6.1f}"
            )
    finally:
        ref.acc_update, ref.heading_update = acc_update0, heading_update0


def fmt_row(name: str, m: dict) -> str:
    conv = (
        f"{m['converging_median_s']:.2f} / {m['converging_max_s']:.2f} | {100 * m['forced_by_max']:.0f} % | "
        f"{m['err_at_converged_median']:.1f} / {m['err_at_converged_p90']:.1f}"
        if "converging_median_s" in m
        else "– | – | –"
    )
    st = "never" if not np.isfinite(m["settle_median_s"]) else f"{m['settle_median_s']:.2f}"
    fb = "never" if not np.isfinite(m["first_below2_median_s"]) else f"{m['first_below2_median_s']:.2f}"
    return (
        f"| {name} | {100 * m['gt5_at5']:.0f} / {100 * m['gt20_at5']:.0f} | {100 * m['gt5_at20']:.0f} / "
        f"{100 * m['gt20_at20']:.0f} | {m['median_at20']:.2f} / {m['max_at20']:.1f} | {fb} | {st} "
        f"({100 * m['never_settled']:.0f} % never) | {conv} |"
    )


def pooled_table(family: str, cells: list[dict]) -> str:
    """Markdown: each filter's fractions pooled over the cells (equal sensors per cell), medians of cell medians."""
    names = list(cells[0]["rows"])
    lines = [
        f"\n### {family} motion, pooled over {len(cells)} configurations ({sum(c['S'] for c in cells)} sensor runs)\n",
        "| filter | >5° / >20° at 5 s | >5° / >20° at 20 s | worst configuration >20° at 20 s | first < 2° (s) | "
        "held < 2° for 1 s (s) / never | CONVERGING (s) / hit max | err when converged median / p90 (°) | "
        "ref. dip beyond gate at 8 s | heading gyro-only > 90 % of 2–20 s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for n in names:
        ms = [c["rows"][n] for c in cells]

        def pct(k, ms=ms):
            return 100 * np.mean([m[k] for m in ms])

        def med(k, ms=ms):
            return np.median([m[k] for m in ms])

        row = (
            f"| {n} | {pct('gt5_at5'):.1f} / {pct('gt20_at5'):.1f} % | "
            f"{pct('gt5_at20'):.1f} / {pct('gt20_at20'):.1f} % "
            f"| {100 * max(m['gt20_at20'] for m in ms):.0f} % | {med('first_below2_median_s'):.2f} | "
            f"{med('settle_median_s'):.2f} / {pct('never_settled'):.1f} % |"
        )
        if "converging_median_s" in ms[0]:
            row += (
                f" {med('converging_median_s'):.2f} / {pct('forced_by_max'):.1f} % | "
                f"{med('err_at_converged_median'):.1f} / {med('err_at_converged_p90'):.1f} | "
                f"{pct('dip_ref_outside_gate'):.1f} % | {pct('gyro_only_2_20_gt90'):.1f} % |"
            )
        else:
            row += " – | – | – | – |"
        lines.append(row)
    lines.append(
        "(fractions pooled over all sensor runs; times and converged errors: median of per-configuration medians)"
    )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--recordings", type=int, default=10, help="recordings per cell (6 sensors each)")
    ap.add_argument("--seconds", type=float, default=21.0, help="length of each recording (s, > 20)")
    ap.add_argument("--starts", type=float, nargs="+", default=[0.0, 0.2, 0.5, 1.0], help="motion onsets (s)")
    ap.add_argument("--rates", type=float, nargs="+", default=[100.0, 285.7], help="sample rates (Hz)")
    ap.add_argument("--errors", nargs="+", default=["ideal", "default"], choices=["ideal", "default"])
    ap.add_argument("--families", nargs="+", default=["procedural", "abrupt"], choices=["procedural", "abrupt"])
    ap.add_argument("--candidate", action="append", default=[], help="NAME:field=value[,field=value]")
    ap.add_argument(
        "--engine",
        action="append",
        default=[],
        help="NAME=path.py: also run that module's run_block (a patched copy of ekf2.py) with default parameters",
    )
    ap.add_argument("--no-vqf", action="store_true", help="skip the VQF peer")
    ap.add_argument("--broad", action="store_true", help="also run EKF#2 default and candidates on BROAD")
    ap.add_argument("--trace", type=int, default=None, help="trace sensor K of the first cell instead")
    ap.add_argument("--json", type=Path, default=None, help="write all figures to this JSON file")
    args = ap.parse_args()

    cands = {"ekf2 default": DEFAULT}
    blocks = {}
    for c in args.candidate:
        name, changes = parse_candidate(c)
        cands[name] = replace(DEFAULT, **changes)
        print(f"candidate {name}: {changes}")
    for e in args.engine:
        name, _, path = e.partition("=")
        cands[name], blocks[name] = DEFAULT, load_engine(Path(path))
        print(f"engine {name}: {path}")

    if args.trace is not None:
        sig = make_signals(
            args.starts[0], args.rates[0], args.errors[0], args.recordings, args.seconds, args.families[0]
        )
        for name, p in cands.items():
            print(f"== {name}")
            trace(sig, args.rates[0], args.trace, p)
        return

    results = []
    t0 = time.perf_counter()
    cells = [(f, e, r, s) for f in args.families for e in args.errors for r in args.rates for s in args.starts]
    for family, errors, rate, start in cells:
        sig = make_signals(start, rate, errors, args.recordings, args.seconds, family)
        S = sig["gyr"].shape[1]
        cell = {"family": family, "errors": errors, "rate": rate, "start": start, "S": S}
        cell.update(motion_intensity(sig, rate, start))
        rows = {}
        for name, p in cands.items():
            q, fl, dip = run_ekf2(sig, rate, p, blocks.get(name))
            rows[name] = metrics(q, sig["q"], rate, fl, p, dip)
        if not args.no_vqf:
            rows["vqf 9D"] = metrics(run_vqf(sig, rate), sig["q"], rate, None, DEFAULT)
        cell["rows"] = rows
        results.append(cell)
        print(
            f"\n### {family} motion, {errors} sensors, {rate:g} Hz, motion from t = {start:g} s ({S} sensors;"
            f" first second of motion: median mean |ω| {cell['gyr_mean']:.2f} rad/s, RMS body acc "
            f"{cell['acc_body_rms']:.2f} m/s²)\n"
        )
        print(
            "| filter | >5° / >20° at 5 s (%) | >5° / >20° at 20 s (%) | err at 20 s median / max (°) | "
            "first < 2° median (s) | held < 2° for 1 s, median (s) | CONVERGING median / max (s) | "
            "hit converge_max_s | "
            "err when converged median / p90 (°) |"
        )
        print("|---|---|---|---|---|---|---|---|---|")
        for name, m in rows.items():
            print(fmt_row(name, m))
        for name, m in rows.items():
            if "dip_ref_err_median" in m:
                print(
                    f"  {name}: reference dip error at 8 s median {m['dip_ref_err_median']:.1f}°, max"
                    f" {m['dip_ref_err_max']:.1f}°, beyond the {np.degrees(cands[name].mag_dip_gate):.0f}° gate"
                    f" {100 * m['dip_ref_outside_gate']:.0f} %; heading gyro-only > 90 % of 2–20 s:"
                    f" {100 * m['gyro_only_2_20_gt90']:.0f} %"
                )
            if m["heading_at20_of_gt5"]:
                h = np.round(m["heading_at20_of_gt5"], 1).tolist()
                v = np.round(m["incl_at20_of_gt5"], 1).tolist()
                print(f"  {name}: sensors > 5° at 20 s, heading {h}, inclination {v} (deg)")
    for family in args.families:
        print(pooled_table(family, [c for c in results if c["family"] == family]))
    print(f"\n(signals and filters: {time.perf_counter() - t0:.1f} s)")
    out = {"cells": results}
    if args.broad:
        t1 = time.perf_counter()
        b = broad_check(cands, blocks)
        out["broad"] = b
        groups = list(next(iter(b.values()))["groups"])
        print("\nBROAD (EKF#2 only), mean of per-trial RMSE (deg): total / heading / inclination; total per group\n")
        print("| variant | all | " + " | ".join(groups) + " |")
        print("|---|---|" + "---|" * len(groups))
        for name, r in b.items():
            o = r["overall"]
            cells = " | ".join(f"{r['groups'][g]:.2f}" for g in groups)
            print(f"| {name} | {o['total']:.2f} / {o['heading']:.2f} / {o['inclination']:.2f} | {cells} |")
        print(f"(BROAD: {time.perf_counter() - t1:.1f} s)")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
