"""Bit-identity check of the EKF#2 fast path: save its outputs once, compare a changed kernel to them.

For a refactor of imocap/core/fusion/ekf2.py that must not change a single bit. ``--save`` runs the
working tree's kernel on every shared BROAD trial and on hard synthetic cases and writes every
output and the final packed state to an .npz; ``--check`` runs them again and compares each array
byte for byte (np.array_equal and equal raw bytes, so even −0.0 vs 0.0 counts). Exit status 1 on
any difference, naming the case.

Cases: the 14 shared BROAD trials (defaults, whole length), two of them in throughput mode and one
with the field at half rate; the synthetic hard case of tests/core/fusion/test_ekf2.py (rest, motion,
a magnet, absent field samples, a gap) under the defaults, EKF#1 and one switch per branch of the
kernel; a 1-kHz walk with the field at 500 Hz (six sensors, time stamps); 40 batched noisy
streams; garbage input; ``step_packed`` in three calls with a padded row; a switch-on gyro bias of
0.03 rad/s at rest, then motion (the detector's bias-σ limit, 472243b: without it the sensor is
never seen at rest, so the other cases do not reach that branch).

    .venv/bin/python bench/fusion_kernel_golden.py --save /tmp/ekf2_golden.npz   # before the change
    .venv/bin/python bench/fusion_kernel_golden.py --check /tmp/ekf2_golden.npz  # after it

--strict compiles a copy of the kernel without its fastmath flags (``arcp``, ``contract``): with
them LLVM may fuse a multiply and an add into one FMA, or divide by a reciprocal, wherever the
surrounding code lets it, so a pure restructuring (a step cut into an inlined function) can move
the last bit of a result. Strict IEEE arithmetic has no such freedom: equal bits there mean the
source computes the same operations in the same order. Compare strict with strict:

    .venv/bin/python bench/fusion_kernel_golden.py --strict --kernel /tmp/ekf2_before.py --save /tmp/strict.npz
    .venv/bin/python bench/fusion_kernel_golden.py --strict --check /tmp/strict.npz

The golden file depends on the machine (numba compiles for its CPU): save and check on the same one.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "core" / "fusion"))

from fusion_signals import synth, wobble  # noqa: E402

from imocap.bench.broad import load_trials  # noqa: E402
from imocap.core.fusion import ekf2  # noqa: E402
from imocap.core.fusion.params import DEFAULT, Ekf1Params  # noqa: E402
from imocap.core.fusion.state import Ekf2State  # noqa: E402

#: one switch per branch of the kernel, on the hard case
VARIANTS = {
    "default": DEFAULT,
    "ekf1": Ekf1Params().to_ekf2(),
    "rate_average": DEFAULT.replace(rate_average=True),
    "unit_acc_residual": DEFAULT.replace(acc_linear_residual=False),
    "heading_only": DEFAULT.replace(mag_heading_only=True),
    "fixed_lag": DEFAULT.replace(mag_delay_estimate=False, mag_delay=0.015),
    "no_prefilter": DEFAULT.replace(acc_prefilter_tau=0.0),
    "no_calib": DEFAULT.replace(acc_calib=False, mag_calib=False),
    "window_50hz": DEFAULT.replace(correction_rate_hz=50.0),
    "window_25hz": DEFAULT.replace(correction_rate_hz=25.0),
}


def _hard_case(seconds: float = 24.0, rate: float = 100.0):
    """As tests/core/fusion/test_ekf2.py: rest, motion, a magnet on the board, absent field samples, a gap."""
    d = synth(seconds=seconds, rate=rate, rate_fn=lambda t: wobble(t) * (t > 6.0)[:, None], gyr_bias=0.006, seed=11)
    mag = d["mag"].copy()
    T = len(mag)
    mag[int(12 * rate) : int(18 * rate)] += np.array([3.0, -15.0, 25.0])
    mag[int(9 * rate) : int(10 * rate) : 2] = np.nan
    t_ns = (np.arange(T) * 1e9 / rate).astype(np.int64)
    t_ns[int(20 * rate) :] += int(0.2e9)
    return d["gyr"], d["acc"], mag, t_ns, rate


def _run(out: dict, name: str, gyr, acc, mag, rate, t_ns=None, params=DEFAULT) -> None:
    gyr, acc, mag = (np.asarray(x, dtype=np.float64) for x in (gyr, acc, mag))
    if gyr.ndim == 2:
        gyr, acc, mag = gyr[:, None], acc[:, None], mag[:, None]
    st, res = ekf2.run_block(Ekf2State.initial(gyr.shape[1], rate, params), gyr, acc, mag, t_ns, params)
    for k, v in res.items():
        out[f"{name}/{k}"] = v
    out[f"{name}/state"] = st.pack()
    out[f"{name}/t_prev"] = st.t_prev_ns


def cases() -> dict[str, np.ndarray]:
    """Every case's outputs and final state, keyed 'case/output'."""
    out: dict[str, np.ndarray] = {}
    for tr in load_trials():
        _run(out, f"broad_{tr.name}", tr.gyr, tr.acc, tr.mag, tr.rate_hz)
        if tr.name.startswith(("21", "32")):
            _run(out, f"broad_{tr.name}_window50", tr.gyr, tr.acc, tr.mag, tr.rate_hz, None, VARIANTS["window_50hz"])
        if tr.name.startswith("21"):
            half = tr.mag.copy()
            half[1::2] = np.nan
            _run(out, f"broad_{tr.name}_halfmag", tr.gyr, tr.acc, half, tr.rate_hz)
    g, a, m, t_ns, rate = _hard_case()
    for v, p in VARIANTS.items():
        _run(out, f"hard_{v}", g, a, m, rate, t_ns, p)
    from imocap.core.sim import synthesize_recording

    rec = synthesize_recording("walk", 6.0, 1000.0, errors=True, mag_rate_hz=500.0, seed=3)
    _run(out, "walk1k_halfmag", rec.gyr, rec.acc, rec.mag, rec.rate_hz, rec.t_ns)
    _run(out, "walk1k_halfmag_window", rec.gyr, rec.acc, rec.mag, rec.rate_hz, rec.t_ns, VARIANTS["window_50hz"])
    rng = np.random.default_rng(1)
    many = [x[:2000, None] + rng.normal(0, s, (2000, 40, 3)) for x, s in ((g, 1e-3), (a, 0.02), (m, 0.3))]
    _run(out, "batched40", *many, rate, t_ns[:2000])
    bad = [x[:2000].copy() for x in (g, a, m)]
    for x, scale in zip(bad, (50.0, 500.0, 5000.0), strict=True):
        idx = rng.integers(0, 2000, 120)
        x[idx] = rng.normal(0, scale, (120, 3))
        x[rng.integers(0, 2000, 40), rng.integers(0, 3, 40)] = np.nan
        x[rng.integers(0, 2000, 20)] = 0.0
        x[rng.integers(0, 2000, 10), 0] = np.inf
    _run(out, "garbage", *bad, rate, t_ns[:2000])
    d = synth(seconds=20.0, rate=100.0, rate_fn=lambda t: wobble(t) * (t > 12.0)[:, None], gyr_bias=0.03, seed=2)
    _run(out, "switch_on_bias", d["gyr"], d["acc"], d["mag"], 100.0)
    # step_packed: three calls, the second one a padded row (time not advancing)
    st = Ekf2State.initial(1, rate)
    X, tp = st.pack(), st.t_prev_ns.copy()
    G, A, M = (np.ascontiguousarray(x[:, None]) for x in (g, a, m))
    T2 = np.ascontiguousarray(t_ns[:, None])
    for i, sl in enumerate((slice(0, 1500), slice(1499, 1500), slice(1500, None))):
        res = ekf2.step_packed(X, tp, G[sl], A[sl], M[sl], T2[sl])
        for k, v in res.items():
            out[f"step_packed{i}/{k}"] = v
    out["step_packed/state"] = X
    out["step_packed/t_prev"] = tp
    return out


def load_kernel(path: Path):
    """The module of a file with ekf2.py's interface (numba caches it beside the file)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def strict_copy(path: Path) -> Path:
    """A copy of the kernel file compiled without fastmath (in a folder of its own: numba's cache
    does not key on compile flags)."""
    import hashlib
    import re

    src = path.read_text()
    strict, n = re.subn(r',\s*"fastmath":\s*\{[^}]*\}', "", src)
    if n == 0:
        raise SystemExit(f"--strict: no fastmath option found in {path}")
    folder = Path("/tmp") / f"ekf2_strict_{hashlib.sha1(strict.encode()).hexdigest()[:12]}"
    folder.mkdir(exist_ok=True)
    out = folder / "ekf2_strict.py"
    out.write_text(strict)
    return out


def _largest_differences(out: dict, gold: dict, bad: list[str]) -> str:
    """Largest |Δ| per output kind over the differing arrays (last-bit moves vs real changes)."""
    worst: dict[str, float] = {}
    for k in bad:
        if k not in out or k not in gold or out[k].shape != gold[k].shape:
            worst[k] = np.inf
            continue
        kind = k.rsplit("/", 1)[-1]
        d = np.abs(out[k].astype(np.float64) - gold[k].astype(np.float64))
        worst[kind] = max(worst.get(kind, 0.0), float(np.nanmax(d)) if d.size else 0.0)
    return "largest |difference| per output: " + ", ".join(f"{k} {v:.3g}" for k, v in sorted(worst.items()))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--save", type=Path, metavar="NPZ", help="write the outputs of this working tree's kernel")
    mode.add_argument("--check", type=Path, metavar="NPZ", help="compare this working tree's kernel to a saved file")
    ap.add_argument("--kernel", type=Path, metavar="PY", help="a scratch copy of ekf2.py to run instead")
    ap.add_argument("--strict", action="store_true", help="compile the kernel without fastmath (see above)")
    args = ap.parse_args()
    if args.kernel or args.strict:
        global ekf2
        path = args.kernel or Path(ekf2.__file__)
        ekf2 = load_kernel(strict_copy(path) if args.strict else path)
    t0, c0 = time.perf_counter(), time.process_time()
    out = cases()
    took = f"{time.perf_counter() - t0:.1f} s wall, {time.process_time() - c0:.1f} s CPU (with compiling)"
    if args.save:
        np.savez_compressed(args.save, **out)
        print(f"saved {len(out)} arrays to {args.save} ({took})")
        return 0
    if not args.check.exists():
        print(f"no golden file {args.check}: make one with --save on the unchanged kernel first")
        return 2
    with np.load(args.check) as ref:
        gold = {k: ref[k] for k in ref.files}
    bad = sorted(set(gold) ^ set(out))
    for k in sorted(set(gold) & set(out)):
        a, b = out[k], gold[k]
        if a.shape != b.shape or a.dtype != b.dtype or a.tobytes() != b.tobytes():
            bad.append(k)
    if bad:
        print(f"DIFFERENT: {len(bad)} of {len(gold)} arrays: {', '.join(bad[:20])}")
        print(_largest_differences(out, gold, bad))
        return 1
    print(f"bit-identical: {len(gold)} arrays ({took})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
