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
from bench.workers import kept_pool
from methods.registry import get_spec, method_names
from shapes.sample_record import LazySamples

# [suite choice] stages per loss: (option, values tried), walked with every network of the loss
# sharing the options. "sum" as a scale is the paper's per-mesh sum (Eq. 11) read literally
# (loss_reduction "sum", loss_scale 1); a number is the per-mesh mean times it. The region target's
# width (`heat_sigma_factor`) is tried with the threshold moved to it (tau', `tau_reference_sigma`).
CALIBRATION_GRID: dict[str, tuple[tuple[str, tuple], ...]] = {
    "region": (("loss_scale", (1.0, 10.0, 100.0, "sum")), ("tau_reference_sigma", (0.01, None)),
               ("heat_sigma_factor", (0.03, 0.02, 0.01))),
    "bce": (("loss_scale", (1.0, 10.0, 100.0)), ("pos_weight", (3.0, 10.0, 30.0)), ("bce_dilate", (0, 1))),
}
# [suite choice] the last stage of every loss: the optimizer and its step size, tried for every
# network with the loss's options, spanning 30x (SGD) and 100x (AdamW: its first calibration kept
# its largest value, 3e-3, so the span was widened). SGD is the recipe (lr 0.05 its value); AdamW's
# update does not grow with the loss's scale, so no loss can win by the size of its gradient.
STEP_GRID: tuple[tuple[str, float], ...] = (
    *(("sgd", lr) for lr in (0.01, 0.02, 0.05, 0.1, 0.3)),
    *(("adamw", lr) for lr in (1e-4, 3e-4, 1e-3, 3e-3, 1e-2)),
)
# [suite choice] where the fitted meshes ship a heat map (Chen's distributions, synthetic v3's
# clicks), the region target is also tried built from the GT points instead, before its width
SHIPPED_MAP_STAGE: tuple[str, tuple] = ("heat_source", ("dataset", "points"))
STEP_OPTION = "step"
DEFAULT_STEPS = 300  # [suite choice] a fifth of quick's 1,500-step budget
VALIDATIONS = 3
CALIBRATION_SEED = 0
CHOICES = ("per-loss", "per-network")


def cell_options(option: str, value: Any) -> dict:
    """The LearnConfig fields one grid value sets, the reduction always explicit."""
    if option == "loss_scale":
        if value == "sum":
            return {"loss_reduction": "sum", "loss_scale": 1.0}
        return {"loss_reduction": "mean", "loss_scale": float(value)}
    if option == STEP_OPTION:
        optimizer, lr = value
        return {"optimizer": optimizer, "lr": float(lr)}
    return {option: value}


def value_label(option: str, value: Any) -> str:
    """How a grid value reads in the tables: "sum (Eq. 11 as written)", "mean x 10", "adamw lr 0.001"."""
    if option == "loss_scale":
        return "sum (Eq. 11 as written)" if value == "sum" else f"mean x {value:g}"
    if option == STEP_OPTION:
        return f"{value[0]} lr {value[1]:g}"
    return str(value)


def config_key(method_config: dict) -> str:
    """A file name for one training: the digest of the method's resolved config (runtime
    fields left out), so that equal options reached by two stages are trained once."""
    from methods.learning.config import MESHCNN_FIELDS, RUNTIME_FIELDS

    # keys of cells trained before a field existed: no network, and MeshCNN's fields on other networks
    kept = {k: v for k, v in method_config.items() if k not in RUNTIME_FIELDS
            and not (k == "network" and v is None)
            and not (k in MESHCNN_FIELDS and method_config.get("model") != "meshcnn")}
    return hashlib.sha256(json.dumps(kept, sort_keys=True, default=str).encode()).hexdigest()[:16]


def methods_by_loss(methods: list[str]) -> dict[str, list[str]]:
    """{loss: [learned methods trained with it]} in registry order."""
    out: dict[str, list[str]] = {}
    for name in methods:
        spec = get_spec(name)
        if spec.learned:
            assert spec.loss is not None  # every learned method names its loss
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


def cell_method(task: CellTask):
    """The method one cell trains: resolved from the UNcalibrated profile (`calibration={}`), so
    that the cell's options are the whole of what it changes (mean x 1 is the profile's own
    loss, not the built-in choice), with the calibration's budget."""
    from methods.registry import create_method

    budget = {"max_steps": task.steps, "eval_every": max(1, task.steps // VALIDATIONS)}
    return create_method(task.method, seed=CALIBRATION_SEED, profile=task.config.profile,
                         device=task.config.device, calibration={}, **{**task.options, **budget})


def _train_cell(task: CellTask) -> dict:
    """Train one method with one set of options on the fit split; its best tuning-split F1,
    the resolved config it trained and its gradient record."""
    from bench.runner import TunedF1Score

    method = cell_method(task)
    resolved = method.config()
    path = Path(task.root) / "cells" / task.method / f"{config_key(resolved)}.json"
    if path.exists():  # the same training: an earlier stage's cell, or a resumed calibration
        return {**read_json(path, fix="delete it to train the cell again"), "options": task.options}
    start = time.perf_counter()
    try:
        method.fit(LazySamples(task.data.fit), seed=CALIBRATION_SEED, workdir=path.with_suffix(""),
                   validation=LazySamples(task.data.tune),
                   val_score=TunedF1Score(task.data.tune, task.config.eval))
    except FloatingPointError as exc:  # a diverged cell scores nothing and is reported as such
        result: dict[str, Any] = {"method": task.method, "options": task.options, "best_val_f1": None,
                                  "diverged": str(exc)}
    else:
        summary = method.training_summary or {}
        result = {"method": task.method, "options": task.options, "best_val_f1": summary.get("best_metric"),
                  "best_step": summary.get("best_step"), "steps": summary.get("steps"),
                  "first_grad_norms": summary.get("first_grad_norms"),
                  "gradients": summary.get("gradients"), "in_region_share": summary.get("in_region_share")}
    result["config"] = resolved
    result["fit_s"] = time.perf_counter() - start
    atomic_write_json(path, result)
    return result


def cell_score(results: list[dict]) -> float:
    """Mean best validation F1 over the loss's networks; a diverged network counts 0."""
    return sum(r["best_val_f1"] or 0.0 for r in results) / max(1, len(results))


def _best(scores: list[float]) -> int:
    """The index of the highest score, the first on ties."""
    return max(range(len(scores)), key=lambda i: (scores[i], -i))


def calibrate(config: RunConfig, out: str | Path, *, steps: int = DEFAULT_STEPS, jobs: int = 1, cache=None,
              grid: dict | None = None, step_grid: tuple | None = STEP_GRID, log=print) -> dict:
    """Walk the grid for every loss of `config.methods`, then the step stage (`step_grid`; None:
    none); writes and returns calibration.json with the choice per loss (`chosen`) and per
    network (`chosen_per_method`: each network's best cell of all it trained)."""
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
    with kept_pool(jobs):  # one pool for every stage: its workers keep prepared meshes and validation views
        for loss, names in groups.items():
            cells += _walk_loss(config, data, root, loss, names, grid, step_grid, steps, jobs, chosen, log)
    record = {"dataset": config.dataset, "profile": config.profile, "steps": steps, "seed": CALIBRATION_SEED,
              "methods": groups, "grid": {k: [[o, list(v)] for o, v in stages] for k, stages in grid.items()},
              "step_grid": [list(v) for v in step_grid or ()],
              "split": data.split_record, "config": config.as_dict(), "cells": cells, "chosen": chosen,
              "chosen_per_method": per_method_choice(cells),
              "provenance": {**started, "finished_utc": datetime.now(timezone.utc).isoformat(timespec="seconds")}}
    atomic_write_json(root / "calibration.json", record)
    return record


def _walk_loss(config: RunConfig, data, root: Path, loss: str, names: list[str], grid: dict, step_grid, steps: int,
               jobs: int, chosen: dict, log) -> list[dict]:
    """The stages of one loss, one map of cells each; `chosen[loss]` follows the kept cells."""
    cells = []
    stages = loss_stages(loss, grid, step_grid, ships_maps=any(s.has_heatmap for s in data.fit))
    for stage, (option, values) in enumerate(stages):
        candidates = [{**chosen[loss], **cell_options(option, value)} for value in values]
        tasks = [CellTask(config, data, str(root), name, options, steps) for options in candidates
                 for name in names]
        results = list(parallel_imap(_train_cell, tasks, jobs=jobs, desc=f"calibrate {loss} {option}",
                                     chunksize=1))
        stage_cells = []
        for i, (value, options) in enumerate(zip(values, candidates, strict=True)):
            mine = results[i * len(names):(i + 1) * len(names)]
            cell: dict[str, Any] = {"loss": loss, "stage": stage, "option": option,
                    "value": list(value) if isinstance(value, tuple) else value,
                    "label": value_label(option, value), "options": options, "score": cell_score(mine),
                    "per_method": mine}
            stage_cells.append(cell)
            log(f"  {loss} {option}={cell['label']}: mean tuning F1 {cell['score']:.4f} ("
                + ", ".join(f"{r['method']} {r['best_val_f1'] if r['best_val_f1'] is not None else 'diverged'}"
                            for r in mine) + ")")
        best = _best([c["score"] for c in stage_cells])
        chosen[loss] = candidates[best]
        for i, cell in enumerate(stage_cells):
            cell["kept"] = i == best
        cells.extend(stage_cells)
        log(f"  {loss}: {option} = {stage_cells[best]['label']} kept")
    return cells


def loss_stages(loss: str, grid: dict, step_grid, *, ships_maps: bool) -> list[tuple[str, tuple]]:
    """The stages one loss walks: its grid, `SHIPPED_MAP_STAGE` before the heat width (or last)
    for the region loss when the fitted meshes ship heat maps, then the step stage."""
    stages = list(grid.get(loss, ()))
    if loss == "region" and ships_maps and all(option != SHIPPED_MAP_STAGE[0] for option, _ in stages):
        at = next((i for i, (option, _) in enumerate(stages) if option == "heat_sigma_factor"), len(stages))
        stages.insert(at, SHIPPED_MAP_STAGE)
    if step_grid:
        stages.append((STEP_OPTION, tuple(step_grid)))
    return stages


def per_method_choice(cells: list[dict]) -> dict[str, dict]:
    """{method: options of the cell in which it reached its own best validation F1}, the first
    such cell on ties (a diverged training counts 0)."""
    best: dict[str, tuple[float, dict]] = {}
    for cell in cells:
        for result in cell["per_method"]:
            score = result["best_val_f1"] or 0.0
            if result["method"] not in best or score > best[result["method"]][0]:
                best[result["method"]] = (score, cell["options"])
    return {name: dict(options) for name, (_, options) in best.items()}


def load_calibration(path: str | Path, profile: str, choice: str = "per-loss") -> dict:
    """{"file", "sha256", "dataset", "steps", "chosen", "choice", "chosen_per_method"} of a
    calibration.json, to be applied per loss or per network (`choice`); ValueError naming the
    file when it is unreadable, not a calibration or made for another profile."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"--calibration {path}: no such file")
    record = read_json(path)
    if not isinstance(record, dict) or not isinstance(record.get("chosen"), dict):
        raise ValueError(f"--calibration {path}: not a calibration.json of `bench calibrate` (no 'chosen' entry)")
    if record.get("profile") != profile:
        raise ValueError(f"--calibration {path}: made for profile {record.get('profile')!r}, this run uses "
                         f"{profile!r}")
    if choice not in CHOICES:
        raise ValueError(f"--calibration-choice {choice!r}: choose from {', '.join(CHOICES)}")
    if choice == "per-network" and not isinstance(record.get("chosen_per_method"), dict):
        raise ValueError(f"--calibration {path}: holds no per-network choice (made before it was recorded); "
                         f"use --calibration-choice per-loss or calibrate again")
    return {"file": str(path.resolve()), "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
            "dataset": record.get("dataset"), "steps": record.get("steps"), "chosen": record["chosen"],
            "choice": choice, "chosen_per_method": record.get("chosen_per_method", {})}


def learned_methods() -> list[str]:
    """The learned methods of `--methods all`."""
    return [name for name in method_names() if get_spec(name).learned]
