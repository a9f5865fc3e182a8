"""``imocap train pose``: BiRAE training as thesis §7.5.5, pre-training on clean then fine-tuning on
augmented sensor orientations (§7.4.1).

Recipe: random 300-frame subsequences, batch 16, Adam with lr decayed ×``lr_decay.rate`` every
``lr_decay.every`` steps (continuous exponential decay, the thesis' 0.9 per 5000 of ~20k steps; a
shorter run scales ``every`` so the total decay is the same), gradient-norm clipping 1, Gaussian NLL
(eq. 7.6 with logsig = log σ), validation every ``val.every`` steps with early stopping on
``val.select`` (``nll``: the validation NLL, the thesis' "loss on validation set"; ``mpjae``: the mean
MPJAE of the 15 joints) after ``val.patience`` evaluations without improvement, the best model of each
phase kept. Resuming with another ``val.select`` restarts the selection from the resumed weights.

Deterministic by ``seed``: the initial weights come from ``seed``; every batch and every dropout mask
is a pure function of (seed, phase, step), so a resumed run repeats the run it continues. The only
exception is ``max_minutes`` (a wall-time guard per phase), which ends a phase early when set.

Files in ``--out``: ``checkpoint.pt`` (last state, for ``--resume``), ``best_<phase>.pt``,
``model.pt`` (the final best weights and config), ``log.jsonl`` (one line per log/validation),
``summary.json``.
"""

from __future__ import annotations

import copy
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import torch

from imocap.core.pose import features
from imocap.train.birae import BiRAE, gaussian_nll, n_params
from imocap.train.data import SplitData, WindowSampler, fixed_windows, load_split
from imocap.train.metrics import pose_metrics

DEFAULTS: dict = {
    "model_id": "birae-6param",
    "seed": 0,
    "threads": 2,
    "data": "data_build/full",
    "kind": "6param",
    "rate_hz": 60.0,
    "model": {"hidden": 512, "layers": 2, "p": 0.2},
    "window": 300,
    "min_len": 60,
    "batch": 16,
    "clip": 1.0,
    "aux_weight": 0.0,
    "lr_decay": {"rate": 0.9, "every": 5000},
    "val": {"every": 250, "patience": 8, "window": 300, "select": "nll"},
    "checkpoint_every": 50,
    "log_every": 10,
    "phases": [
        {"name": "pretrain", "inputs": "clean", "steps": 20000, "lr": 1e-3},
        {"name": "finetune", "inputs": "aug", "steps": 5000, "lr": 5e-4},
    ],
}


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load_config(path: str | Path) -> dict:
    """A training config (JSON5) over DEFAULTS."""
    import json5

    return _merge(DEFAULTS, json5.loads(Path(path).read_text()))


def _seed_of(*parts: int) -> int:
    return int(np.random.SeedSequence(list(parts)).generate_state(1, dtype=np.uint64)[0] >> 1)


def aux_indices(config: dict) -> list[int]:
    """Input columns the auxiliary head reconstructs: the rates of the 3-parameter+rate input (§7.5.4),
    or the accelerations of the DIP-style input (DIP's auxiliary task)."""
    if config.get("aux_weight", 0.0) <= 0:
        return []
    if config["kind"] == "dip":
        return list(range(45, features.N_INPUTS_DIP))  # [5 × 9 matrix entries, 5 × 3 accelerations]
    if config["kind"] != "3param_rate":
        raise ValueError(
            "aux_weight > 0 needs kind '3param_rate' or 'dip' (the auxiliary task reconstructs the rates "
            "or the accelerations)"
        )
    return [6 * s + 3 + k for s in range(5) for k in range(3)]  # per segment [3 params, 3 rates]


def _model_of(config: dict) -> BiRAE:
    return BiRAE(**config["model"], n_in=features.n_inputs(config["kind"]), aux=len(aux_indices(config)))


def build_model(config: dict) -> BiRAE:
    torch.manual_seed(config["seed"])
    return _model_of(config)


def select_score(v: dict, select: str) -> float:
    """The validation score that early stopping and model selection minimise."""
    if select == "nll":
        return v["nll"]
    if select == "mpjae":
        return v["mpjae_deg"]["all15"]
    raise ValueError(f"val.select must be 'nll' or 'mpjae', got '{select}'")


def lr_at(config: dict, phase: dict, step: int) -> float:
    d = config["lr_decay"]
    return phase["lr"] * d["rate"] ** (step / d["every"])


class Validator:
    """Fixed validation windows of one input variant; NLL and pose metrics of a model on them."""

    def __init__(self, data: SplitData, window: int):
        self.x, self.y, self.w = fixed_windows(data, window)

    @torch.no_grad()
    def __call__(self, model: BiRAE, chunk: int = 32) -> dict:
        model.eval()
        mus, lss = [], []
        for i in range(0, len(self.x), chunk):
            mu, ls = model(torch.from_numpy(self.x[i : i + chunk]))
            mus.append(mu.numpy())
            lss.append(ls.numpy())
        mu, ls = np.concatenate(mus), np.concatenate(lss)
        nll = float(
            gaussian_nll(torch.from_numpy(mu), torch.from_numpy(ls), torch.from_numpy(self.y), torch.from_numpy(self.w))
        )
        return {"nll": nll} | pose_metrics(mu, ls, self.y, self.w)


def _save(path: Path, obj: dict) -> None:
    tmp = path.with_suffix(".tmp")
    torch.save(obj, tmp)
    tmp.replace(path)


def train(
    config: dict,
    out: str | Path,
    resume: bool = False,
    progress: bool = True,
    command: str = "",
    stop_after: int | None = None,
    init_state: dict | None = None,
) -> dict | None:
    """Run every phase of ``config``; returns the summary (also written to ``out/summary.json``).

    stop_after: stop (checkpointed, returns None) after this many steps of this invocation; continue
    with ``resume=True``. init_state: start from these weights (a state_dict) instead of ``seed``'s
    random ones (fine-tuning, :mod:`imocap.train.finetune`); a resumed checkpoint's weights win.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(int(config.get("threads", 2)))
    ckpt_path = out / "checkpoint.pt"
    if ckpt_path.exists() and not resume:
        raise FileExistsError(f"{ckpt_path} exists: pass --resume to continue it, or another --out")
    data_dir = Path(config["data"])
    aux_idx = aux_indices(config)
    model = build_model(config)
    if init_state is not None:
        model.load_state_dict(init_state)
    state = {"phase": 0, "step": 0, "best": math.inf, "best_state": None, "bad": 0, "history": [], "elapsed": 0.0}
    opt_state = None
    if resume and ckpt_path.exists():
        ck = torch.load(ckpt_path, weights_only=False)
        model.load_state_dict(ck["model"])
        opt_state, state = ck["optimizer"], ck["state"]
        if state.get("select", "nll") != config["val"]["select"]:  # criterion changed: restart the selection
            state.update(best=math.inf, best_state=None, bad=0, best_step=None)
    state["select"] = config["val"]["select"]
    (out / "config.json").write_text(json.dumps(config, indent=2) + "\n")
    log = (out / "log.jsonl").open("a")

    def emit(rec: dict) -> None:
        log.write(json.dumps(rec) + "\n")
        log.flush()

    emit(
        {"event": "start", "resume": resume, "params": n_params(model), "command": command, "state_step": state["step"]}
    )
    cache: dict[str, SplitData] = {}
    steps_here = 0

    def split(name: str, inputs: str) -> SplitData:
        key = f"{name}/{inputs}"
        if key not in cache:
            cache[key] = load_split(data_dir / f"{name}.npz", config["kind"], inputs, config["rate_hz"])
        return cache[key]

    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    phases = config["phases"]
    while state["phase"] < len(phases):
        pi = state["phase"]
        phase = phases[pi]
        train_data = split("train", phase["inputs"])
        sampler = WindowSampler(train_data, config["window"], config["min_len"])
        validate = Validator(split("val", phase["inputs"]), config["val"]["window"])
        opt = torch.optim.Adam(model.parameters(), lr=phase["lr"])
        if opt_state is not None:
            opt.load_state_dict(opt_state)
            opt_state = None
        t_phase = time.monotonic() - state.get("phase_elapsed", 0.0)
        max_s = 60.0 * phase.get("max_minutes", math.inf)
        stop_reason = "steps"
        bar = Progress(
            TextColumn(f"[bold]{phase['name']}[/]"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("loss {task.fields[loss]:.3f} val {task.fields[val]:.3f}"),
            TimeElapsedColumn(),
            TimeRemainingColumn(),
            disable=not progress,
        )
        with bar:
            task = bar.add_task(
                phase["name"], total=phase["steps"], completed=state["step"], loss=math.nan, val=state["best"]
            )
            model.train()
            t_log, losses = time.monotonic(), []
            while state["step"] < phase["steps"]:
                step = state["step"]
                x, y, w = sampler.batch(config["batch"], (config["seed"], pi, step))
                g = torch.Generator().manual_seed(_seed_of(config["seed"], pi, step, 1))
                mask = model.dropout_mask(x.shape[:2], generator=g)
                for grp in opt.param_groups:
                    grp["lr"] = lr_at(config, phase, step)
                xt, wt = torch.from_numpy(x), torch.from_numpy(w)
                mu, ls, rec = model.forward_aux(xt, mask)
                loss = gaussian_nll(mu, ls, torch.from_numpy(y), wt)
                if rec is not None:
                    err = ((rec - xt[..., aux_idx]) ** 2).mean(-1)
                    loss = loss + config["aux_weight"] * (err * wt).sum() / wt.sum().clamp_min(1.0)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                gnorm = float(torch.nn.utils.clip_grad_norm_(model.parameters(), config["clip"]))
                opt.step()
                losses.append(loss.item())
                state["step"] = step = step + 1
                bar.update(task, completed=step, loss=losses[-1])
                if step % config["log_every"] == 0:
                    now = time.monotonic()
                    emit(
                        {
                            "phase": phase["name"],
                            "step": step,
                            "loss": float(np.mean(losses)),
                            "grad_norm": gnorm,
                            "lr": lr_at(config, phase, step - 1),
                            "s_per_step": (now - t_log) / len(losses),
                        }
                    )
                    t_log, losses = now, []
                is_val = step % config["val"]["every"] == 0 or step == phase["steps"]
                if is_val:
                    v = validate(model)
                    model.train()
                    score = select_score(v, config["val"]["select"])
                    improved = score < state["best"]
                    if improved:
                        state["best"], state["bad"] = score, 0
                        state["best_state"] = {k: t.clone() for k, t in model.state_dict().items()}
                        state["best_step"] = step
                    else:
                        state["bad"] += 1
                    rec = {"phase": phase["name"], "step": step, "val": v, "improved": improved}
                    state["history"].append(rec)
                    emit(rec)
                    bar.update(task, val=v["nll"])
                    if state["bad"] >= config["val"]["patience"]:
                        stop_reason = "early stopping"
                    if time.monotonic() - t_phase > max_s:
                        stop_reason = "max_minutes"
                state["phase_elapsed"] = time.monotonic() - t_phase
                if step % config["checkpoint_every"] == 0 or is_val:
                    _save(ckpt_path, {"model": model.state_dict(), "optimizer": opt.state_dict(), "state": state})
                steps_here += 1
                if stop_after is not None and steps_here >= stop_after:
                    _save(ckpt_path, {"model": model.state_dict(), "optimizer": opt.state_dict(), "state": state})
                    emit({"event": "paused", "phase": phase["name"], "step": step})
                    log.close()
                    return None
                if stop_reason != "steps":
                    break
        # phase done: continue from its best weights
        if state["best_state"] is not None:
            model.load_state_dict(state["best_state"])
        _save(out / f"best_{phase['name']}.pt", {"model": model.state_dict(), "config": config})
        emit(
            {
                "event": "phase_end",
                "phase": phase["name"],
                "steps": state["step"],
                "stop": stop_reason,
                "best_val": state["best"],
                "select": config["val"]["select"],
                "best_step": state.get("best_step"),
                "minutes": state["phase_elapsed"] / 60.0,
            }
        )
        state["phases_done"] = state.get("phases_done", []) + [
            {
                "name": phase["name"],
                "inputs": phase["inputs"],
                "steps_run": state["step"],
                "stop": stop_reason,
                "best_step": state.get("best_step"),
                "best_val": state["best"],
                "select": config["val"]["select"],
                "minutes": state["phase_elapsed"] / 60.0,
            }
        ]
        state.update(phase=pi + 1, step=0, best=math.inf, best_state=None, bad=0, phase_elapsed=0.0, best_step=None)
        _save(ckpt_path, {"model": model.state_dict(), "optimizer": None, "state": state})
    # final evaluation on val (clean and augmented inputs) with the final weights
    summary = {
        "model_id": config["model_id"],
        "params": n_params(model),
        "command": command,
        "phases": state["phases_done"],
        "data": {"train": split("train", phases[-1]["inputs"]).summary(), "val": split("val", "clean").summary()},
        "val": {inp: Validator(split("val", inp), config["val"]["window"])(model) for inp in ("clean", "aug")},
    }
    _save(out / "model.pt", {"model": model.state_dict(), "config": config, "summary": summary})
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    emit({"event": "done"})
    log.close()
    return summary


def load_trained(path: str | Path) -> tuple[BiRAE, dict, dict]:
    """The model, config and summary from a run's ``model.pt``."""
    ck = torch.load(path, weights_only=False)
    model = _model_of(ck["config"])
    model.load_state_dict(ck["model"])
    return model.eval(), ck["config"], ck.get("summary", {})


def command_line() -> str:
    import shlex

    return " ".join(shlex.quote(a) for a in ["imocap", *sys.argv[1:]])
