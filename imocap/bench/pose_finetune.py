"""Before/after of a fine-tuned pose model on the held-out part of its exercise set (issue 16 item 6).

    imocap bench pose-finetune --model MODEL_DIR [--samples 8] [--json OUT]

A model folder written by ``imocap train pose --finetune BASE --data DIR`` carries, in model.json's
``fine_tuned`` block, the base model folder (path and sha256 of its ONNX file), the exercise folder
``DIR`` and the clips held out of fine-tuning. This bench scores the base model and the fine-tuned one
on exactly those held-out clips, in the same run, with :func:`imocap.bench.pose.run` in mode
``segments`` (ideal segment orientations plus the dataset builder's sensor augmentation, offline,
M MC-dropout passes): MPJAE per thesis group, σ coverage within 1σ and 2σ, Spearman ρ(σ, |error|),
SIP and global angular error. Paths in the block are as given at fine-tuning (run from the same
folder, normally the repository root).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from imocap.bench.pose import BenchError, run

#: the result keys copied from imocap.bench.pose.run per model.
KEPT = ("model_id", "clips", "frames", "mpjae_deg", "sigma")


def fine_tuned_block(model_dir: Path) -> dict:
    """model.json's ``fine_tuned`` block of a fine-tuned model folder (BenchError if there is none)."""
    card_path = Path(model_dir) / "model.json"
    if not card_path.is_file():
        raise BenchError(f"--model {model_dir}: no model.json there (give a folder written by --finetune)")
    block = json.loads(card_path.read_text()).get("fine_tuned")
    if not block:
        raise BenchError(f"--model {model_dir}: not a fine-tuned model (model.json has no 'fine_tuned' block)")
    return block


def _summary(r: dict) -> dict:
    out = {k: r[k] for k in KEPT}
    out["transpose"] = {k: r["transpose"][k] for k in ("sip_err_deg", "ang_err_deg")}
    return out


def before_after(model_dir: str | Path, samples: int = 8, seed: int = 0, progress=None) -> dict:
    """{'before': base model, 'after': fine-tuned model, 'delta': after − before} on the held-out clips."""
    model_dir = Path(model_dir)
    ft = fine_tuned_block(model_dir)
    base = Path(ft["base_model"]["path"])
    base_onnx = base / ft["base_model"]["file"]
    if not base_onnx.is_file():
        raise BenchError(f"base model {base} (from {model_dir}/model.json) not found: run from where it was tuned")
    if hashlib.sha256(base_onnx.read_bytes()).hexdigest() != ft["base_model"]["sha256"]:
        raise BenchError(f"{base_onnx} is not the model {model_dir} was tuned from (its sha256 differs)")
    data = Path(ft["data"]["path"])
    mapping = Path(ft["data"]["mapping"]) if ft["data"].get("mapping") else None
    held = ft["split"]["heldout"]
    kw = dict(data=data, mapping=mapping, only=held, samples=samples, seed=seed, train_data=None, with_speed=False)
    before = _summary(run(model_dir=base, progress=progress, **kw))
    after = _summary(run(model_dir=model_dir, progress=progress, **kw))
    delta = {
        "mpjae_deg": {g: after["mpjae_deg"][g] - before["mpjae_deg"][g] for g in before["mpjae_deg"]},
        "within_1sigma": after["sigma"]["within_1sigma"] - before["sigma"]["within_1sigma"],
        "spearman": after["sigma"]["spearman"] - before["sigma"]["spearman"],
    }
    return {
        "base_model": ft["base_model"]["model_id"],
        "model": json.loads((model_dir / "model.json").read_text())["model_id"],
        "data": str(data),
        "heldout_clips": held,
        "mode": "segments (ideal + the builder's sensor augmentation), offline, MC dropout",
        "samples": samples,
        "before": before,
        "after": after,
        "delta": delta,
    }


def markdown(r: dict) -> str:
    """A before/after table of :func:`before_after`'s result."""
    rows = [
        f"held-out part of {r['data']}: {r['before']['clips']} clips, {r['before']['frames']} frames at 60 Hz, "
        f"mode segments, offline, M={r['samples']}",
        "",
        "| model | distal | tracking | other | all 15 | within 1σ | within 2σ | Spearman | SIP err (deg) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for label, m in (("before", r["before"]), ("after", r["after"])):
        e, s = m["mpjae_deg"], m["sigma"]
        rows.append(
            f"| {label}: `{m['model_id']}` | {e['distal']:.2f} | {e['tracking']:.2f} | {e['other']:.2f} | "
            f"{e['all15']:.2f} | {100 * s['within_1sigma']:.1f} % | {100 * s['within_2sigma']:.1f} % | "
            f"{s['spearman']:.2f} | {m['transpose']['sip_err_deg']:.2f} |"
        )
    b, a = r["before"]["mpjae_deg"], r["after"]["mpjae_deg"]
    rows.append(
        "| after / before | "
        + " | ".join(f"{a[g] / b[g]:.2f}×" for g in ("distal", "tracking", "other", "all15"))
        + f" | {100 * r['delta']['within_1sigma']:+.1f} points | | {r['delta']['spearman']:+.2f} | |"
    )
    return "\n".join(rows)


def main(model_dir: Path, json_path: Path | None = None, samples: int = 8, seed: int = 0) -> dict:
    """Run, print the markdown table, write JSON."""
    r = before_after(model_dir, samples=samples, seed=seed)
    print(markdown(r))
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(r, indent=2) + "\n")
        print(f"wrote {json_path}")
    return r
