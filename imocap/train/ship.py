"""Ship a trained run: ONNX export, torch↔onnxruntime check, optional int8, sidecar, golden I/O.

``imocap train export --run runs/birae-6param --out models/birae-6param`` writes ``model.onnx``
(fp32) and ``model.json``; with ``--int8`` also ``model.int8.onnx`` if its validation accuracy stays
within ``INT8_TOLERANCE_DEG`` of fp32 (mean MPJAE over the 15 joints), recorded in the sidecar either way.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from imocap.train.data import fixed_windows, load_split
from imocap.train.export import agreement, export_onnx, ort_session, quantize_int8, run_ort, sidecar
from imocap.train.metrics import pose_metrics

INT8_TOLERANCE_DEG = 0.25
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


def ship(run: str | Path, out: str | Path, int8: bool = False, golden: bool = True) -> dict:
    """Export ``run``/model.pt to ``out``/model.onnx (+ model.json, optional model.int8.onnx)."""
    from imocap.train.train import load_trained

    run, out = Path(run), Path(out)
    if not (run / "model.pt").exists():
        raise FileNotFoundError(f"{run / 'model.pt'} not found: train first (imocap train pose --out {run})")
    model, config, summary = load_trained(run / "model.pt")
    onnx_path = export_onnx(model, out / "model.onnx")
    diff = agreement(model, onnx_path)
    val_npz = Path(config["data"]) / "val.npz"
    hp = (model.hidden, model.p)
    val = {"fp32": evaluate_onnx(onnx_path, val_npz, config["kind"], "aug", *hp)}
    extra: dict = {"export_check": {"max_abs_diff": diff, "what": "torch eval vs onnxruntime, ones and MC masks"}}
    if int8:
        q = quantize_int8(onnx_path, out / "model.int8.onnx")
        val["int8"] = evaluate_onnx(q, val_npz, config["kind"], "aug", *hp)
        d = val["int8"]["deterministic"]["mpjae_deg"]["all15"] - val["fp32"]["deterministic"]["mpjae_deg"]["all15"]
        ok = d <= INT8_TOLERANCE_DEG
        extra["int8"] = {
            "file": q.name if ok else None,
            "bytes": q.stat().st_size,
            "mpjae_all15_increase_deg": d,
            "tolerance_deg": INT8_TOLERANCE_DEG,
            "shipped": ok,
        }
        if not ok:
            q.unlink()
    extra |= {
        "training": {
            "command": summary.get("command"),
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
    if golden:
        write_golden(onnx_path, *hp)
    return meta


def main() -> None:  # pragma: no cover - used by hand: python -m imocap.train.ship RUN OUT [--int8]
    import sys

    meta = ship(sys.argv[1], sys.argv[2], int8="--int8" in sys.argv)
    print(json.dumps({k: meta[k] for k in ("file", "bytes", "export_check")}, indent=2))


if __name__ == "__main__":  # pragma: no cover
    main()
