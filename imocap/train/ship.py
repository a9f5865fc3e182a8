"""Ship a trained run: ONNX export, torch↔onnxruntime check, optional int8, sidecar, golden I/O.

``imocap train export --run runs/birae-6param --out models/birae-6param`` writes ``model.onnx``
(fp32) and ``model.json``; with ``--int8`` also ``model.int8.onnx`` if its validation accuracy stays
within ``INT8_TOLERANCE_DEG`` of fp32 (mean MPJAE over the 15 joints) and its σ coverage within
``INT8_TOLERANCE_COVERAGE``; the comparison is recorded in the sidecar either way.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from imocap.train.data import fixed_windows, load_split
from imocap.train.export import agreement, export_onnx, ort_session, quantize_int8, run_ort, sidecar
from imocap.train.metrics import pose_metrics
from imocap.train.stream import add_stream

INT8_TOLERANCE_DEG = 0.25
#: int8 must also keep the σ coverage (fraction within 1σ) within this of fp32.
INT8_TOLERANCE_COVERAGE = 0.02
GOLDEN = Path("tests/golden/pose_model_io.npz")


def mc_predict(sess, x: np.ndarray, hidden: int, p: float, m: int = 0, seed: int = 0, chunk: int = 32):
    """mu, logsig [N, T, 45] of windows x [N, T, 30]; m > 0: MC dropout with m masks, σ² = mean σ_a² + var μ."""
    rng = np.random.default_rng(seed)
    mus, lss = [], []
    for i in range(0, len(x), chunk):
        xb = x[i : i + chunk]
        if m <= 0:
            mu, ls = run_ort(sess, xb, np.ones((*xb.shape[:2], hidden), np.float32))
        else:
            xr = np.repeat(xb, m, axis=0)
            mask = (rng.random((*xr.shape[:2], hidden), dtype=np.float32) >= p).astype(np.float32) / np.float32(1 - p)
            mu_s, ls_s = run_ort(sess, xr, mask)
            mu_s = mu_s.reshape(len(xb), m, *mu_s.shape[1:])
            var_a = np.exp(2.0 * ls_s.reshape(len(xb), m, *ls_s.shape[1:]))
            mu = mu_s.mean(1)
            ls = 0.5 * np.log(var_a.mean(1) + mu_s.var(1))  # law of total variance (not eq. 7.8's mix)
        mus.append(mu)
        lss.append(ls)
    return np.concatenate(mus), np.concatenate(lss)


def evaluate_onnx(path, npz, kind: str, inputs: str, hidden: int, p: float, m: int = 8, window: int = 300) -> dict:
    """Metrics of an ONNX model on a builder split (fixed 300-frame windows): deterministic and MC-m."""
    data = load_split(npz, kind, inputs)
    x, y, w = fixed_windows(data, window)
    sess = ort_session(path, threads=2)
    out = {"inputs": inputs, "split": Path(npz).name, "data": data.summary()}
    out["deterministic"] = pose_metrics(*mc_predict(sess, x, hidden, p, 0), y, w)
    if m > 0:
        out[f"mc{m}"] = pose_metrics(*mc_predict(sess, x, hidden, p, m), y, w)
    return out


def write_golden(onnx_path: str | Path, hidden: int, p: float, path: Path = GOLDEN, seed: int = 0) -> Path:
    """A fixed input, mask (row 0 all ones, row 1 an MC mask) and the ORT outputs of ``onnx_path``."""
    rng = np.random.default_rng(seed)
    x = (0.5 * rng.standard_normal((2, 40, 30))).astype(np.float32)
    mask = np.ones((2, 40, hidden), np.float32)
    mask[1] = (rng.random((40, hidden)) >= p).astype(np.float32) / np.float32(1 - p)
    mu, logsig = run_ort(ort_session(onnx_path), x, mask)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, x=x, mask=mask, mu=mu, logsig=logsig)
    return path


def ship(run: str | Path, out: str | Path, int8: bool = False, golden: str | Path | None = None) -> dict:
    """Export ``run``/model.pt to ``out``/model.onnx (+ model.json, optional model.int8.onnx).

    golden: also write the golden ONNX I/O file there (the 6-parameter model's is ``GOLDEN``)."""
    from imocap.train.train import load_trained

    run, out = Path(run), Path(out)
    if not (run / "model.pt").exists():
        raise FileNotFoundError(f"{run / 'model.pt'} not found: train first (imocap train pose --out {run})")
    model, config, summary = load_trained(run / "model.pt")
    onnx_path = export_onnx(model, out / "model.onnx")
    diff = agreement(model, onnx_path)
    val_npz = Path(config["data"]) / "val.npz"
    hp = (model.hidden, model.p)
    val = {
        "fp32": evaluate_onnx(onnx_path, val_npz, config["kind"], "aug", *hp),
        "fp32_clean": evaluate_onnx(onnx_path, val_npz, config["kind"], "clean", *hp, m=0),
    }
    extra: dict = {"export_check": {"max_abs_diff": diff, "what": "torch eval vs onnxruntime, ones and MC masks"}}
    if int8:
        q = quantize_int8(onnx_path, out / "model.int8.onnx")
        val["int8"] = evaluate_onnx(q, val_npz, config["kind"], "aug", *hp)
        f32, i8 = val["fp32"]["deterministic"], val["int8"]["deterministic"]
        d = i8["mpjae_deg"]["all15"] - f32["mpjae_deg"]["all15"]
        dc = i8["sigma"]["within_1sigma"] - f32["sigma"]["within_1sigma"]
        ok = d <= INT8_TOLERANCE_DEG and abs(dc) <= INT8_TOLERANCE_COVERAGE
        extra["int8"] = {
            "file": q.name if ok else None,
            "bytes": q.stat().st_size,
            "mpjae_all15_increase_deg": d,
            "within_1sigma_change": dc,
            "tolerance_deg": INT8_TOLERANCE_DEG,
            "tolerance_coverage": INT8_TOLERANCE_COVERAGE,
            "shipped": ok,
        }
        if not ok:
            q.unlink()
    invocations = []
    if (run / "log.jsonl").exists():
        for line in (run / "log.jsonl").read_text().splitlines():
            rec = json.loads(line)
            if rec.get("event") == "start":
                invocations.append({"command": rec.get("command"), "from_step": rec.get("state_step")})
    extra |= {
        "training": {
            "command": summary.get("command"),
            "invocations": invocations,
            "config": config,
            "phases": summary.get("phases"),
            "params": summary.get("params"),
            "data": summary.get("data"),
        },
        "val_metrics": {"torch_deterministic": summary.get("val"), "onnx": val},
    }
    meta = sidecar(
        model,
        onnx_path,
        model_id=config["model_id"],
        kind=config["kind"],
        rate_hz=config["rate_hz"],
        trained=True,
        extra=extra,
    )
    meta["stream"] = add_stream(model, out)
    if golden:
        write_golden(onnx_path, *hp, path=Path(golden))
    return meta


def main() -> None:  # pragma: no cover - used by hand: python -m imocap.train.ship RUN OUT [--int8]
    import sys

    meta = ship(sys.argv[1], sys.argv[2], int8="--int8" in sys.argv, golden=GOLDEN if "--golden" in sys.argv else None)
    print(json.dumps({k: meta[k] for k in ("file", "bytes", "export_check")}, indent=2))


if __name__ == "__main__":  # pragma: no cover
    main()


def _fmt_metrics(m: dict) -> str:
    g = m["mpjae_deg"]
    s = m["sigma"]
    return (
        f"| {g['distal']:.2f} | {g['tracking']:.2f} | {g['other']:.2f} | {g['all15']:.2f} | "
        f"{100 * s['within_1sigma']:.1f} % | {s['spearman']:.2f} |"
    )


def model_card(out: str | Path, test: dict | None = None, reading: str = "") -> Path:
    """Write ``out``/MODEL_CARD.md from ``out``/model.json and the one test-split evaluation, if given
    (``{"aug": evaluate_onnx(...), "clean": ...}``)."""
    out = Path(out)
    meta = json.loads((out / "model.json").read_text())
    tr = meta["training"]
    cfg = tr["config"]
    onnx_val = meta["val_metrics"]["onnx"]
    rows = []
    for prec, ev in onnx_val.items():
        for mode in ("deterministic", "mc8"):
            if mode in ev:
                rows.append(
                    f"| val ({ev['data']['minutes']} min), {ev['inputs']} inputs, {prec.split('_')[0]}, {mode} "
                    + _fmt_metrics(ev[mode])
                )
    for ev in (test or {}).values():
        for mode in ("deterministic", "mc8"):
            if mode in ev:
                rows.append(
                    f"| **test** HDM05 mm+tr ({ev['data']['minutes']} min), {ev['inputs']} inputs, fp32, {mode} "
                    + _fmt_metrics(ev[mode])
                )
    phases = "\n".join(
        f"- {p['name']} on {p['inputs']} inputs: {p['steps_run']} steps ({p['minutes']:.1f} min), stop: {p['stop']}, "
        f"best val {p.get('select', 'nll')} {p['best_val']:.3f} at step {p['best_step']}"
        for p in tr["phases"]
    )
    inv = tr.get("invocations") or [{"command": tr["command"], "from_step": 0}]
    commands = "\n".join(f"{i['command']}    # from step {i['from_step']}" for i in inv)
    notes = "\n".join(f"- {n}" for n in tr.get("notes", []))
    src = ", ".join(f"{k} {v}" for k, v in tr["data"]["train"]["minutes_by_source"].items())
    int8 = meta.get("int8")
    int8_line = (
        "not measured"
        if not int8
        else (
            f"`quantize_dynamic` QInt8 per channel ({int8['bytes']:,} B): on val mean MPJAE "
            f"{int8['mpjae_all15_increase_deg']:+.2f}°, within-1σ "
            f"{100 * int8.get('within_1sigma_change', 0):+.1f} points "
            f"(tolerances {int8['tolerance_deg']}°, {100 * int8.get('tolerance_coverage', 0):.0f} points): "
            f"{'shipped as model.int8.onnx' if int8['shipped'] else 'not shipped'}"
        )
    )
    names = {"6param": "6-parameter", "3param_rate": "3-parameter + angular-rate", "6d": "6D", "dip": "DIP-style"}
    kind_name = names.get(meta["input_kind"], meta["input_kind"])
    golden = " --golden tests/golden/pose_model_io.npz" if meta["input_kind"] == "6param" else ""
    text = f"""# {meta["model_id"]}: BiRAE, {kind_name} input

Full-body pose (15 SMPL joints' exp-maps, the other 9 identity, root from the pelvis segment) with
per-component aleatoric σ from the five end segments' orientations relative to the pelvis
(`imocap.core.pose.features`, kind `{meta["input_kind"]}`, {meta["rate_hz"]:.0f} Hz), thesis ch. 7.

## Model

- BiRAE (§7.5.1): Linear(30→{meta["hidden"]}) + ReLU, dropout p={meta["dropout_p"]} as a multiplicative
  mask input, {meta["layers"]}-layer Bi-LSTM({meta["hidden"]}), linear heads `mu` and `logsig` (log σ, rad).
  {tr["params"]:,} parameters. The thesis uses H=512; H={meta["hidden"]} fits this project's budget (one
  training run ≤ 75 min on 2 shared CPU cores) and serving (docs/pose-runtime-notes.md §4: cost grows with H²).
- `model.onnx`: {meta["bytes"]:,} B, fp32, opset {meta["opset"]}, inputs `x` [B,T,30] and `mask`
  [B,T,{meta["hidden"]}] (all ones = deterministic; MC dropout: `(U[0,1) >= p) / (1-p)` per element),
  outputs `mu`, `logsig` [B,T,45]; dynamic B and T. `model.json`: interface, provenance, metrics.
- int8: {int8_line}.
- torch vs onnxruntime: max |Δ| {meta["export_check"]["max_abs_diff"]:.1e}.

## Training

```
imocap data build --out data_build/full
{commands}
imocap train export --run runs/{meta["model_id"]} --out models/{meta["model_id"]} --int8{golden}
```
{notes}

Recipe §7.5.5: random {cfg["window"]}-frame windows, batch {cfg["batch"]}, Adam, lr ×{cfg["lr_decay"]["rate"]} every
{cfg["lr_decay"]["every"]} steps (the thesis' 0.9 per 5000 of ~20k steps, scaled to this shorter run), gradient
clipping {cfg["clip"]}, Gaussian NLL (eq. 7.6), validation every {cfg["val"]["every"]} steps with early stopping,
best weights kept; seed {cfg["seed"]}, {cfg["threads"]} torch threads.
{phases}

On a GPU the same recipe runs unchanged with more steps and H=512 (the thesis sizes): raise `steps`,
`max_minutes` and `model.hidden` in a copy of the config.

## Data and licences

Training data ({tr["data"]["train"]["minutes"]} min after augmentation; minutes by source: {src}),
built by `imocap data build` (retargeting, mirroring, time warp, random heading; sensor noise, yaw drift,
magnetic interference for the augmented inputs):

- CMU Graphics Lab Motion Capture Database (mocap.cs.cmu.edu; funded by NSF EIA-0196217): free for all
  uses, may be included in commercially-sold products but not resold directly.
- HDM05 (Universität Bonn / HdM Stuttgart), actors bd, bk (train) and dg (validation): CC BY-SA 3.0.
  Actors mm and tr are the test split, never used for training, tuning or selection.
- Procedural motion generated by imocap (Apache-2.0).

**Weights licence**: the weights are trained on CC BY-SA 3.0 material (HDM05); to respect its
share-alike term we release them under **CC BY-SA 3.0**, with attribution to HDM05 (Müller et al.,
"Documentation Mocap Database HDM05", 2007) and to the CMU database as above. The code is Apache-2.0.

## Metrics

MPJAE (deg) per thesis group (distal = shoulders and hips, tracking = knees, elbows, head, other =
spine1–3, neck, collars), σ coverage = fraction of exp-map components with |error| ≤ σ (68.3 % if
calibrated), Spearman ρ(σ, |error|). 300-frame windows, offline bidirectional; `mc8` = M=8 MC-dropout
masks, σ² = mean σ_a² + var μ (law of total variance; the thesis' eq. 7.8 mixes σ and σ²).
Inputs: the builder's augmented orientations (`aug`: noise, impulses, yaw drift, magnetic interference)
or its ideal ones (`clean`). The test split was evaluated once, after training, for this card only.

| set | distal | tracking | other | all 15 | within 1σ | Spearman |
|---|---|---|---|---|---|---|
{chr(10).join(rows)}

Thesis synthetic-test reference (H=512, AMASS): distal 11.5°, tracking 6.1°, other 8.2°.
"""
    path = out / "MODEL_CARD.md"
    path.write_text(text + (f"\n{reading.strip()}\n" if reading else ""))
    return path
