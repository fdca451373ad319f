"""`bench calibrate`: the loss options of the learned methods, chosen on the tuning split.

    bench calibrate --dataset synthetic --out runs/calibrate [--steps 300] [--jobs 2]
    bench run --methods all --calibration runs/calibrate/calibration.json --out runs/main

One protocol for every network: the options of a LOSS (its scale and, for the BCE target,
`pos_weight` and the GT dilation) are chosen per loss, not per network, on the mean over
the loss's networks of their best validation F1 on the tuning split (the tuned F1 that
selects checkpoints in `bench run`), every network trained with the same short budget
(`--steps`, the profile's recipe laid over it, validated three times), seed 0. Nothing is
fitted on the tuning split and the test split is never read.

The grid is walked one option at a time in `CALIBRATION_GRID` order (coordinate-wise): each
stage tries its values with the options chosen so far, keeps the best, and the next stage
starts from it. Each cell is stored as it finishes (`cells/<method>/<cell>.json`), so a
killed calibration resumes; `calibration.json` holds every cell, the choice per loss and
provenance. `bench run --calibration FILE` applies the choice to every network of each loss
(options given with `--option` still win) and records the file and its digest in run.json.
"""
from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from bench.config import RunConfig
from bench.executors import parallel_imap
from bench.provenance import provenance
from bench.store import atomic_write_json, read_json
from methods.registry import get_spec, method_names

# [suite choice] stages per loss: (option, values tried). "sum" as a scale is the paper's
# per-mesh sum (Eq. 11) read literally: loss_reduction "sum", loss_scale 1.
CALIBRATION_GRID: dict[str, tuple[tuple[str, tuple], ...]] = {
    "region": (("loss_scale", (1.0, 10.0, 100.0, "sum")), ("tau_reference_sigma", (0.01, None))),
    "bce": (("loss_scale", (1.0, 10.0, 100.0)), ("pos_weight", (3.0, 10.0, 30.0)), ("bce_dilate", (0, 1))),
}
DEFAULT_STEPS = 300  # [suite choice] a fifth of quick's 1,500-step budget
VALIDATIONS = 3
CALIBRATION_SEED = 0


def cell_options(option: str, value: Any) -> dict:
    """The LearnConfig fields one grid value sets."""
    if option == "loss_scale" and value == "sum":
        return {"loss_reduction": "sum", "loss_scale": 1.0}
    return {option: value}


def config_key(method_config: dict) -> str:
    """A file name for one training: the digest of the method's resolved config (runtime
    fields left out), so that equal options reached by two stages are trained once."""
    from methods.learning.config import RUNTIME_FIELDS

    kept = {k: v for k, v in method_config.items() if k not in RUNTIME_FIELDS}
    return hashlib.sha256(json.dumps(kept, sort_keys=True, default=str).encode()).hexdigest()[:16]


def methods_by_loss(methods: list[str]) -> dict[str, list[str]]:
    """{loss: [learned methods trained with it]} in registry order."""
    out: dict[str, list[str]] = {}
    for name in methods:
        spec = get_spec(name)
        if spec.learned:
            out.setdefault(spec.loss, []).append(name)
    return out


@dataclass(frozen=True)
class CellTask:
    config: RunConfig
    data: Any  # bench.runner.PreparedData
    root: str
    method: str
    options: dict
    steps: int


def _train_cell(task: CellTask) -> dict:
    """Train one method with one set of options on the fit split; its best tuning-split F1."""
    from bench.runner import TunedF1Score
    from methods.registry import create_method

    budget = {"max_steps": task.steps, "eval_every": max(1, task.steps // VALIDATIONS)}
    method = create_method(task.method, seed=CALIBRATION_SEED, profile=task.config.profile,
                           device=task.config.device, **{**task.options, **budget})
    path = Path(task.root) / "cells" / task.method / f"{config_key(method.config())}.json"
    if path.exists():  # the same training: an earlier stage's cell, or a resumed calibration
        return {**read_json(path, fix="delete it to train the cell again"), "options": task.options}
    start = time.perf_counter()
    try:
        method.fit(task.data.fit, seed=CALIBRATION_SEED, workdir=path.with_suffix(""), validation=task.data.tune,
                   val_score=TunedF1Score(task.data.tune, task.config.eval))
    except FloatingPointError as exc:  # a diverged cell scores nothing and is reported as such
        result = {"method": task.method, "options": task.options, "best_val_f1": None, "diverged": str(exc)}
    else:
        summary = method.training_summary or {}
        result = {"method": task.method, "options": task.options, "best_val_f1": summary.get("best_metric"),
                  "best_step": summary.get("best_step"), "steps": summary.get("steps"),
                  "first_grad_norms": summary.get("first_grad_norms"),
                  "in_region_share": summary.get("in_region_share")}
    result["fit_s"] = time.perf_counter() - start
    atomic_write_json(path, result)
    return result


def cell_score(results: list[dict]) -> float:
    """Mean best validation F1 over the loss's networks; a diverged network counts 0."""
    return sum(r["best_val_f1"] or 0.0 for r in results) / max(1, len(results))


def calibrate(config: RunConfig, out: str | Path, *, steps: int = DEFAULT_STEPS, jobs: int = 1, cache=None,
              grid: dict | None = None, log=print) -> dict:
    """Walk the grid for every loss of `config.methods`; writes and returns calibration.json."""
    from bench.runner import prepare_data

    grid = CALIBRATION_GRID if grid is None else grid
    started = provenance()
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    data = prepare_data(config, cache=cache, jobs=jobs)
    groups = methods_by_loss(list(config.methods))
    log(f"{config.dataset}: calibrating {', '.join(f'{k}: {v}' for k, v in groups.items())} on "
        f"{len(data.fit)} fitted / {len(data.tune)} tuning meshes, {steps} steps per cell -> {root}")
    chosen: dict[str, dict] = {loss: {} for loss in groups}
    cells = []
    for loss, names in groups.items():
        for stage, (option, values) in enumerate(grid.get(loss, ())):
            candidates = [{**chosen[loss], **cell_options(option, value)} for value in values]
            tasks = [CellTask(config, data, str(root), name, options, steps) for options in candidates
                     for name in names]
            results = list(parallel_imap(_train_cell, tasks, jobs=jobs, desc=f"calibrate {loss} {option}",
                                         chunksize=1))
            scores = []
            for i, (value, options) in enumerate(zip(values, candidates, strict=True)):
                mine = results[i * len(names):(i + 1) * len(names)]
                score = cell_score(mine)
                scores.append(score)
                cells.append({"loss": loss, "stage": stage, "option": option, "value": value, "options": options,
                              "score": score, "per_method": mine})
                log(f"  {loss} {option}={value}: mean tuning F1 {score:.4f} ("
                    + ", ".join(f"{r['method']} {r['best_val_f1'] if r['best_val_f1'] is not None else 'diverged'}"
                                for r in mine) + ")")
            best = max(range(len(values)), key=lambda i: (scores[i], -i))
            chosen[loss] = candidates[best]
            for i, cell in enumerate(cells[-len(values):]):
                cell["kept"] = i == best
            log(f"  {loss}: {option} = {values[best]} kept")
    record = {"dataset": config.dataset, "profile": config.profile, "steps": steps, "seed": CALIBRATION_SEED,
              "methods": groups, "grid": {k: [[o, list(v)] for o, v in stages] for k, stages in grid.items()},
              "split": data.split_record, "config": config.as_dict(), "cells": cells, "chosen": chosen,
              "provenance": {**started, "finished_utc": datetime.now(timezone.utc).isoformat(timespec="seconds")}}
    atomic_write_json(root / "calibration.json", record)
    return record


def load_calibration(path: str | Path, profile: str) -> dict:
    """{"file", "sha256", "chosen"} of a calibration.json; ValueError naming the file when it
    is unreadable, not a calibration or made for another profile."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"--calibration {path}: no such file")
    record = read_json(path)
    if not isinstance(record, dict) or not isinstance(record.get("chosen"), dict):
        raise ValueError(f"--calibration {path}: not a calibration.json of `bench calibrate` (no 'chosen' entry)")
    if record.get("profile") != profile:
        raise ValueError(f"--calibration {path}: made for profile {record.get('profile')!r}, this run uses "
                         f"{profile!r}")
    return {"file": str(path.resolve()), "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
            "dataset": record.get("dataset"), "steps": record.get("steps"), "chosen": record["chosen"]}


def learned_methods() -> list[str]:
    """The learned methods of `--methods all`."""
    return [name for name in method_names() if get_spec(name).learned]


def markdown_table(record: dict) -> str:
    """The calibration as a Markdown table: loss, option, value, mean and per-network F1, kept."""
    lines = ["| loss | option | value | mean tuning F1 | per network | kept |", "|---|---|---|---:|---|---|"]
    for cell in record["cells"]:
        per = ", ".join(f"{r['method']} {r['best_val_f1']:.3f}" if r["best_val_f1"] is not None
                        else f"{r['method']} diverged" for r in cell["per_method"])
        lines.append(f"| {cell['loss']} | {cell['option']} | {cell['value']} | {cell['score']:.4f} | {per} | "
                     f"{'yes' if cell.get('kept') else ''} |")
    return "\n".join(lines)
