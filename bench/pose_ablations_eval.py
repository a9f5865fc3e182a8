"""Evaluate the equal-budget pose ablations (bench/pose_ablations.sh) as the shipped model's card does.

Each finished run ``runs/ablation-<kind>/model.pt`` is exported to ``runs/ablation-<kind>/model.onnx``
(not committed) and evaluated with onnxruntime on the builder's val split (model selection used
only val) and on the HDM05 test actors (evaluation only), augmented inputs, 300-frame windows,
offline bidirectional, deterministic and MC dropout M=8 (σ² = mean σ_a² + var μ):
MPJAE per thesis group, σ coverage, Spearman (``imocap.train.ship.mc_predict``,
``imocap.train.metrics.pose_metrics``). The shipped ``models/birae-6param`` (the full-budget run) is
measured in the same run as the peer. Writes ``--json`` and prints a Markdown table.

    nice .venv/bin/python bench/pose_ablations_eval.py --json runs/ablations_eval.json [--kinds 6param 6d dip]
        [--no-shipped] [--dip-statures 1.55 1.90] [--dip-zero-acc]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from imocap.train.data import fixed_windows, load_split
from imocap.train.export import export_onnx, ort_session
from imocap.train.metrics import pose_metrics
from imocap.train.ship import mc_predict

DATA = Path("data_build/full")
SHIPPED = Path("models/birae-6param")


def evaluate(
    onnx: Path, kind: str, hidden: int, p: float, split: str, m: int, threads: int, height=None, zero_acc=False
) -> dict:
    """Deterministic and (m > 0) MC-m metrics of one ONNX model on one split's augmented inputs;
    kind dip only: height, the stature (m) of the body whose sensor sites give the accelerations;
    zero_acc: feed zero accelerations (how much the model uses them)."""
    data = load_split(DATA / f"{split}.npz", kind, "aug", acc_height_m=height)
    x, y, w = fixed_windows(data, 300)
    if zero_acc:
        x[..., 45:] = 0.0
    sess = ort_session(onnx, threads=threads)
    out = {"split": split, "minutes": data.summary()["minutes"]}
    out["deterministic"] = pose_metrics(*mc_predict(sess, x, hidden, p, 0), y, w)
    if m > 0:
        out[f"mc{m}"] = pose_metrics(*mc_predict(sess, x, hidden, p, m), y, w)
    return out


def run_models(kinds: list[str], shipped: bool = True) -> dict[str, dict]:
    """name → {onnx, kind, hidden, p, training}: the finished ablation runs and the shipped model."""
    from imocap.train.train import load_trained

    models = {}
    for kind in kinds:
        run = Path(f"runs/ablation-{kind}")
        if not (run / "model.pt").exists():
            print(f"{run}: not trained yet (bench/pose_ablations.sh), skipped")
            continue
        model, config, summary = load_trained(run / "model.pt")
        onnx = export_onnx(model, run / "model.onnx")
        models[f"ablation-{kind}"] = {
            "onnx": onnx,
            "kind": kind,
            "hidden": model.hidden,
            "p": model.p,
            "training": {"params": summary.get("params"), "phases": summary.get("phases")},
        }
    if not shipped:
        return models
    meta = json.loads((SHIPPED / "model.json").read_text())
    models["shipped birae-6param"] = {
        "onnx": SHIPPED / "model.onnx",
        "kind": meta["input_kind"],
        "hidden": meta["hidden"],
        "p": meta["dropout_p"],
        "training": {"params": meta["training"]["params"], "phases": meta["training"]["phases"]},
    }
    return models


def table(results: dict[str, dict], m: int) -> str:
    rows = ["| model | set | mode | distal | tracking | other | all 15 | within 1σ | Spearman |", "|" + "---|" * 9]
    for name, r in results.items():
        for split in ("val", "test"):
            for mode in [k for k in ("deterministic", f"mc{m}") if k in r[split]]:
                g = r[split][mode]["mpjae_deg"]
                s = r[split][mode]["sigma"]
                rows.append(
                    f"| {name} | {split} | {mode} | {g['distal']:.2f} | {g['tracking']:.2f} | {g['other']:.2f} | "
                    f"{g['all15']:.2f} | {100 * s['within_1sigma']:.1f} % | {s['spearman']:.2f} |"
                )
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", required=True, help="output JSON path")
    ap.add_argument("--kinds", nargs="+", default=["6param", "6d", "dip"], help="ablation runs to evaluate")
    ap.add_argument("--mc", type=int, default=8, help="MC-dropout masks M (default 8)")
    ap.add_argument("--threads", type=int, default=1, help="onnxruntime threads (default 1)")
    ap.add_argument("--no-shipped", action="store_true", help="skip the shipped models/birae-6param peer")
    ap.add_argument(
        "--dip-zero-acc", action="store_true", help="also evaluate the DIP-style run on test with zero accelerations"
    )
    ap.add_argument(
        "--dip-statures",
        nargs="*",
        type=float,
        default=[],
        help="also evaluate the DIP-style run on test (deterministic) with accelerations of a body of these "
        "statures (m; training used the default 1.75 m body): its sensitivity to where the sensors sit",
    )
    args = ap.parse_args()
    results = {}
    for name, spec in run_models(args.kinds, not args.no_shipped).items():
        t0, c0 = time.monotonic(), time.process_time()
        res = {"kind": spec["kind"], "training": spec["training"]}
        for split in ("val", "test"):
            res[split] = evaluate(spec["onnx"], spec["kind"], spec["hidden"], spec["p"], split, args.mc, args.threads)
        if spec["kind"] == "dip":
            for h in args.dip_statures:
                ev = evaluate(spec["onnx"], "dip", spec["hidden"], spec["p"], "test", 0, args.threads, height=h)
                res[f"test_acc_body_{h:.2f}m"] = ev
                g = ev["deterministic"]["mpjae_deg"]
                print(
                    f"{name} test, accelerations of a {h:.2f} m body: "
                    + ", ".join(f"{k} {v:.2f}" for k, v in g.items())
                )
            if args.dip_zero_acc:
                ev = evaluate(spec["onnx"], "dip", spec["hidden"], spec["p"], "test", 0, args.threads, zero_acc=True)
                res["test_zero_acc"] = ev
                g = ev["deterministic"]["mpjae_deg"]
                print(f"{name} test, zero accelerations: " + ", ".join(f"{k} {v:.2f}" for k, v in g.items()))
        res["eval_wall_s"], res["eval_cpu_s"] = time.monotonic() - t0, time.process_time() - c0
        results[name] = res
        print(f"{name}: evaluated in {res['eval_wall_s']:.0f} s wall, {res['eval_cpu_s']:.0f} s CPU", flush=True)
    Path(args.json).write_text(json.dumps(results, indent=2, default=str) + "\n")
    print(table(results, args.mc))


if __name__ == "__main__":
    main()
