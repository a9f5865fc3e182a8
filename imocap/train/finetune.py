"""``imocap train pose --finetune MODEL --data DIR``: adapt a shipped pose model to an exercise set.

Thesis §7.6.8: fine-tuning on a small set of the target activities (ground truth from an optical or
inertial capture, sensor orientations synthesised from it) closes most of the gap on motion the
training data under-represents, and recalibrates σ. Steps:

1. **Weights**: the base model folder's ``model.onnx`` back into a torch BiRAE
   (:mod:`imocap.train.from_onnx`; no torch checkpoint is shipped).
2. **Split by clip** (:func:`split_clips`, deterministic, no randomness): the mocap files below ``DIR``
   (any format the importer reads, ``--mapping`` as ``imocap data``), sorted by path, are grouped by
   activity — the file name without its trailing take numbers (``HDM_dg_squat1Reps_037_120`` →
   ``HDM_dg_squat1Reps``, ``13_29`` → ``13``). In each group every ``holdout_every``-th clip (the
   k-th, 2k-th, …) is **held out**; a group of 2 to k−1 clips gives its last; a single clip is kept
   for fine-tuning. Of the remaining clips, every ``val_every``-th in path order (at least one) is the
   trainer's **validation** part (early stopping, best weights); the rest is **fine-tuning** data.
   The held-out clips are never seen: neither trained on nor selected on.
3. **Arrays**: the dataset builder's recipe per clip (:mod:`imocap.core.dataset.build`): the clip and
   ``variants`` augmented copies (retarget, mirror, time warp, heading), sensor orientations by forward
   kinematics and their augmented copy, written as ``<out>/data/{train,val}.npz``.
4. **Fine-tune** with the project's trainer (:func:`imocap.train.train.train`: phases, resumable
   checkpoints, progress, NLL) from the recovered weights, the recipe ``configs/finetune.json5``
   (one short phase on augmented inputs, lr 1e-4 — a tenth of pre-training's).
5. **Export** (:func:`imocap.train.ship.ship`) to a model folder whose model.json has a ``fine_tuned``
   block (provenance "fine-tuned from <model_id> on <DIR>", base sha256, split, recipe) and a
   MODEL_CARD.md; then **before/after** on the held-out clips
   (:func:`imocap.bench.pose_finetune.before_after`, also ``imocap bench pose-finetune --model``).

Clips of the shared data's test split (HDM05 actors mm and tr) are refused.
"""

from __future__ import annotations

import fnmatch
import json
import re
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from imocap.train.from_onnx import ModelFolderError, load_model_folder

DEFAULT_CONFIG = Path(__file__).resolve().parent / "configs" / "finetune.json5"
HOLDOUT_EVERY = 3
VAL_EVERY = 4
_TAKE = re.compile(r"[_\-\s]*\d+$")


class FinetuneError(ValueError):
    """Fine-tuning cannot run as asked; the message says what to change."""


@dataclass(frozen=True)
class ClipSplit:
    """Relative clip paths of each part (sorted)."""

    finetune: list[str]
    val: list[str]
    heldout: list[str]


def activity_of(rel: str) -> str:
    """A clip's activity group: its file name without format suffixes and trailing take numbers."""
    name = Path(rel).name.split(".")[0]
    while _TAKE.search(name) and _TAKE.sub("", name):
        name = _TAKE.sub("", name)
    return str(Path(rel).parent / name)


def split_clips(rels: list[str], holdout_every: int = HOLDOUT_EVERY, val_every: int = VAL_EVERY) -> ClipSplit:
    """Deterministic split of clip paths into fine-tuning, validation and held-out parts (module doc, step 2)."""
    if holdout_every < 2 or val_every < 2:
        raise FinetuneError("--holdout-every and --val-every must be ≥ 2")
    groups: dict[str, list[str]] = {}
    for r in sorted(rels):
        groups.setdefault(activity_of(r), []).append(r)
    held, kept = [], []
    for clips in groups.values():
        for j, r in enumerate(clips):
            last_of_small = 2 <= len(clips) < holdout_every and j == len(clips) - 1
            (held if (j + 1) % holdout_every == 0 or last_of_small else kept).append(r)
    kept.sort()
    val = [r for j, r in enumerate(kept) if (j + 1) % val_every == 0] or kept[-1:]
    train = [r for r in kept if r not in val]
    if not held or not train or not val:
        raise FinetuneError(
            f"{len(rels)} clips give {len(train)} to fine-tune on, {len(val)} to validate and {len(held)} to hold out: "
            "fine-tuning needs at least one of each (give at least 3 clips, 2 of one activity)"
        )
    return ClipSplit(train, val, sorted(held))


def select_files(data: Path, include: list[str] | None = None) -> list[str]:
    """Relative paths of the mocap files below ``data`` that match any ``include`` glob (all when None)."""
    from imocap.bench.pose import BenchError, mocap_files

    try:
        rels = [str(p.relative_to(data)) for p in mocap_files(data)]
    except BenchError as e:
        raise FinetuneError(str(e).replace("--data", "--data (the exercise set)")) from None
    if include:
        rels = [
            r for r in rels if any(fnmatch.fnmatch(r, pat) or fnmatch.fnmatch(Path(r).name, pat) for pat in include)
        ]
        if not rels:
            raise FinetuneError(f"--data {data}: no mocap file matches --include {' '.join(include)}")
    return rels


def clip_sequences(data: Path, rels: list[str], config: dict, mapping: Path | None) -> list:
    """The builder's sequences (original + ``variants`` augmented copies) of each clip."""
    from imocap.core.dataset.build import BuildConfig, make_sequence, motion_variants

    bcfg = BuildConfig(seed=config["seed"], variants=int(config.get("variants", 1)))
    out = []
    for rel in rels:
        motion = read_clip(data / rel, mapping)
        for k, m in enumerate(motion_variants(motion, bcfg, rel)):
            out.append(make_sequence(m, bcfg, f"{rel}/{k}", motion.source, motion.licence))
    return out


def read_clip(path: Path, mapping: Path | None):
    """A clip at 60 Hz on its own segment lengths; FinetuneError if unreadable or in the test split."""
    from imocap.core.mocap import load_motion

    try:
        motion = load_motion(path, rate_hz=60.0, mapping=mapping)
    except Exception as e:  # noqa: BLE001 - any importer failure names the file
        raise FinetuneError(f"cannot read {path}: {e}") from None
    if motion.meta.get("split") == "test":
        raise FinetuneError(
            f"{path} is in the shared data's test split (HDM05 actors mm, tr): never fine-tune on it; "
            "leave those actors out of --data"
        )
    return motion


def data_request(data: Path, split: ClipSplit, config: dict, replay: Path | None) -> dict:
    """What the fine-tuning arrays are built from (a resumed run rebuilds them when this changed)."""
    req = {"data": str(data), "split": asdict(split), "variants": config.get("variants", 1), "seed": config["seed"]}
    return req | {"replay": {"file": str(replay), "minutes": config["replay_minutes"]} if replay else None}


def build_data(data: Path, split: ClipSplit, out: Path, config: dict, mapping: Path | None, replay=None) -> dict:
    """Write ``out``/train.npz and val.npz (the fine-tuning and validation parts, plus ``replay``'s
    rehearsal sequences in train: :mod:`imocap.train.replay`); returns the manifest."""
    from imocap.core.dataset.build import write_split
    from imocap.core.mocap.datasets import DATASETS

    out.mkdir(parents=True, exist_ok=True)
    manifest = {"request": data_request(data, split, config, replay), "splits": {}}
    for name, rels in (("train", split.finetune), ("val", split.val)):
        manifest["splits"][name] = write_split(out / f"{name}.npz", clip_sequences(data, rels, config, mapping))
    if replay is not None:
        from imocap.train.replay import append_replay

        held = [Path(r).name.split(".")[0] for r in split.heldout]
        added = append_replay(out / "train.npz", replay, config["replay_minutes"], config["seed"], held)
        manifest["replay"] = added
        train = manifest["splits"]["train"]
        train["minutes"] += added["minutes"]
        for src in added["minutes_by_source"]:
            ds = DATASETS.get(src)
            train["licences"][src] = ds.licence if ds else "Apache-2.0 (generated by imocap)"
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    return manifest


def finetune_config(card: dict, sizes: dict, config_path: Path, data_dir: Path, model_id: str, **over) -> dict:
    """The trainer's config: ``config_path`` over the trainer's DEFAULTS, kind and rate from the card,
    sizes (``BiRAE.config()``) from the recovered model.

    over: steps, lr, threads (None: keep the config's)."""
    from imocap.train.train import load_config

    cfg = load_config(config_path)
    cfg |= {"model_id": model_id, "data": str(data_dir), "kind": card["input_kind"], "rate_hz": card["rate_hz"]}
    cfg["model"] = {k: sizes[k] for k in ("hidden", "layers", "p")}
    cfg["aux_weight"] = 0.0  # the auxiliary head is not in the ONNX file
    if over.get("threads") is not None:
        cfg["threads"] = over["threads"]
    if len(cfg["phases"]) != 1:
        raise FinetuneError(f"{config_path}: a fine-tuning config has one phase, it has {len(cfg['phases'])}")
    phase = cfg["phases"][0]
    for key in ("steps", "lr"):
        if over.get(key) is not None:
            phase[key] = over[key]
    if phase["steps"] < 1 or phase["lr"] <= 0:
        raise FinetuneError("--steps must be ≥ 1 and --lr > 0")
    return cfg


def default_model_id(card: dict, data: Path) -> str:
    slug = re.sub(r"[^A-Za-z0-9]+", "-", data.resolve().name).strip("-").lower() or "data"
    return f"{card['model_id']}-ft-{slug}"


def finetune(
    model_dir: str | Path,
    data: str | Path,
    out: str | Path | None = None,
    *,
    model_out: str | Path | None = None,
    config_path: str | Path = DEFAULT_CONFIG,
    steps: int | None = None,
    lr: float | None = None,
    threads: int | None = None,
    include: list[str] | None = None,
    mapping: str | Path | None = None,
    holdout_every: int = HOLDOUT_EVERY,
    val_every: int = VAL_EVERY,
    model_id: str | None = None,
    replay: str | Path | None = None,
    replay_minutes: float | None = None,
    samples: int = 8,
    resume: bool = False,
    progress: bool = True,
    command: str = "",
) -> dict:
    """Fine-tune ``model_dir`` on ``data`` (module doc); returns the before/after report (also written to
    ``<model_out>/finetune_report.json``)."""
    from imocap.train.train import train

    model_dir, data = Path(model_dir), Path(data)
    mapping = Path(mapping) if mapping is not None else None
    if mapping is not None and not mapping.is_file():
        raise FinetuneError(f"--mapping {mapping} not found")
    try:
        base, card = load_model_folder(model_dir)
    except ModelFolderError as e:
        raise FinetuneError(f"--finetune: {e}") from None
    rels = select_files(data, include)
    split = split_clips(rels, holdout_every, val_every)
    model_id = model_id or default_model_id(card, data)
    out = Path(out) if out is not None else Path("runs") / model_id
    model_out = Path(model_out) if model_out is not None else out / "model"
    if (out / "checkpoint.pt").exists() and not resume:
        raise FinetuneError(f"{out / 'checkpoint.pt'} exists: pass --resume to continue it, or another --out")
    cfg = finetune_config(
        card, base.config(), Path(config_path), out / "data", model_id, steps=steps, lr=lr, threads=threads
    )
    replay = Path(replay) if replay is not None else None
    if replay_minutes is not None:
        cfg["replay_minutes"] = replay_minutes
    if replay is not None and (not replay.is_file() or cfg.get("replay_minutes", 0) <= 0):
        raise FinetuneError(f"--replay {replay}: give a built train.npz (imocap data build) and --replay-minutes > 0")
    t0, c0 = time.monotonic(), time.process_time()
    manifest_path = out / "data" / "manifest.json"
    want = data_request(data, split, cfg, replay)
    same = manifest_path.exists() and json.loads(manifest_path.read_text()).get("request") == want
    manifest = (
        json.loads(manifest_path.read_text()) if same else build_data(data, split, out / "data", cfg, mapping, replay)
    )
    build_s = time.monotonic() - t0
    val_before = validate_base(base, out / "data" / "val.npz", cfg)
    summary = train(cfg, out, resume=resume, progress=progress, command=command, init_state=base.state_dict())
    train_s, train_cpu = time.monotonic() - t0 - build_s, time.process_time() - c0
    block = provenance(model_dir, card, data, mapping, split, cfg, summary, include, holdout_every, val_every)
    block["val_before"] = val_before
    block["timing"] = {"build_s": build_s, "train_wall_s": train_s, "cpu_s_build_and_train": train_cpu}
    block["data"]["minutes"] = {k: v["minutes"] for k, v in manifest["splits"].items()}
    block["data"]["licences"] = manifest["splits"]["train"]["licences"]
    block["data"]["replay"] = manifest.get("replay")
    export(out, model_out, block)
    from imocap.bench.pose_finetune import before_after, markdown

    report = before_after(model_out, samples=samples)
    report["timing"] = block["timing"] | {"total_wall_s": time.monotonic() - t0}
    report["model_dir"] = str(model_out)
    (model_out / "finetune_report.json").write_text(json.dumps(report, indent=2) + "\n")
    write_card(model_out, block, markdown(report))
    return report


def validate_base(base, val_npz: Path, cfg: dict) -> dict:
    """The base model's score on the validation part (the trainer's Validator: what fine-tuning starts from)."""
    from imocap.train.data import load_split
    from imocap.train.train import Validator

    v = Validator(load_split(val_npz, cfg["kind"], cfg["phases"][0]["inputs"], cfg["rate_hz"]), cfg["val"]["window"])
    r = v(base)
    return {"nll": r["nll"], "mpjae_deg": r["mpjae_deg"], "sigma": r["sigma"]}


def provenance(model_dir, card, data, mapping, split: ClipSplit, cfg, summary, include, holdout_every, val_every):
    """The model.json ``fine_tuned`` block."""
    from imocap.train.export import sha256

    return {
        "from": f"fine-tuned from {card['model_id']} on {data}",
        "base_model": {
            "model_id": card["model_id"],
            "path": str(model_dir),
            "file": card.get("file", "model.onnx"),
            "sha256": sha256(model_dir / card.get("file", "model.onnx")),
        },
        "data": {"path": str(data), "mapping": str(mapping) if mapping else None, "include": include},
        "split": asdict(split)
        | {
            "rule": f"by clip: clips grouped by activity (file name without take numbers), every clip number "
            f"{holdout_every}, {2 * holdout_every}, … of a group held out (a smaller group of 2 or more clips "
            f"gives its last, a single clip is kept); of the rest every clip number {val_every}, "
            f"{2 * val_every}, … in path order validates",
        },
        "command": summary.get("command"),
        "recipe": {k: cfg[k] for k in ("phases", "lr_decay", "window", "batch", "val", "seed", "threads")}
        | {"variants": cfg.get("variants", 1)},
        "phases": summary.get("phases"),
    }


def export(run: Path, model_out: Path, block: dict) -> dict:
    """ONNX export and check of the run (ship), then the ``fine_tuned`` block into model.json."""
    from imocap.train.ship import ship

    ship(run, model_out)
    card_path = model_out / "model.json"
    meta = json.loads(card_path.read_text())
    meta["fine_tuned"] = block
    card_path.write_text(json.dumps(meta, indent=2) + "\n")
    return meta


def write_card(model_out: Path, block: dict, before_after_md: str) -> Path:
    """MODEL_CARD.md of a fine-tuned model: provenance, split, recipe, held-out before/after, licences."""
    meta = json.loads((model_out / "model.json").read_text())
    sp, ph = block["split"], block["phases"][-1]
    mins = block["data"].get("minutes", {})
    inc = block["data"]["include"]
    matching = f" (files matching {' '.join(inc)})" if inc else ""
    vb = block.get("val_before")
    base_val = (
        f"{vb['mpjae_deg']['all15']:.3f}" if vb and ph["select"] == "mpjae" else (f"{vb['nll']:.3f}" if vb else "?")
    )
    rp, rc = block["data"].get("replay"), block["recipe"]
    rehearsal = (
        f"\nRehearsal: {rp['minutes']:.2f} min ({rp['sequences']} sequences) of `{rp['file']}` mixed into the "
        f"fine-tuning data ({', '.join(f'{k} {v}' for k, v in rp['minutes_by_source'].items())})."
        if rp
        else ""
    )
    licences = "\n".join(f"- {lic}" for lic in sorted(set(block["data"].get("licences", {}).values())))
    text = f"""# {meta["model_id"]}: {block["from"]}

Fine-tuned (thesis §7.6.8) from `{block["base_model"]["model_id"]}` (`{block["base_model"]["path"]}`, model.onnx
sha256 `{block["base_model"]["sha256"][:16]}…`) on the exercise set `{block["data"]["path"]}`{matching}.
Same interface as the base model (model.json: {meta["input_kind"]} input, H={meta["hidden"]}, {meta["rate_hz"]:g} Hz);
torch vs onnxruntime max |Δ| {meta["export_check"]["max_abs_diff"]:.1e}.

## Command

```
{block["command"]}
imocap bench pose-finetune --model {model_out}
```

## Split (by clip, deterministic)

{sp["rule"]}: {len(sp["finetune"])} clips fine-tune ({mins.get("train", 0):.2f} min of training data with their
augmented copies{" and the rehearsal data" if block["data"].get("replay") else ""}),
{len(sp["val"])} validate ({mins.get("val", 0):.2f} min), {len(sp["heldout"])} held out (never trained or selected on):
{", ".join(Path(r).name.split(".")[0] for r in sp["heldout"])}.

## Recipe

{ph["steps_run"]} steps of `{ph["name"]}` on {ph["inputs"]} inputs ({ph["minutes"]:.1f} min), stop: {ph["stop"]},
best val {ph["select"]} {ph["best_val"]:.3f} at step {ph["best_step"]} (the base model: {base_val});
lr {block["recipe"]["phases"][0]["lr"]:g}, batch {block["recipe"]["batch"]}, {block["recipe"]["window"]}-frame windows,
{rc["variants"]} augmented copies per clip, seed {rc["seed"]}, {rc["threads"]} torch thread(s).{rehearsal}

## Held-out before/after

{before_after_md}

## Licences

The weights derive from `{block["base_model"]["model_id"]}` and keep its licence (its MODEL_CARD.md; the shipped
models are CC BY-SA 3.0 because they are trained on HDM05); the exercise data's own terms apply as well:
{licences}
"""
    path = model_out / "MODEL_CARD.md"
    path.write_text(text)
    return path
