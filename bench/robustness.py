"""`bench robustness`: every finished unit of a run scored on perturbed copies of its test split.

Nothing is refitted or retuned: a classical unit is rebuilt from its recorded options, a
learned one is loaded from its selected checkpoint (`models/<method>/seed<s>/best.pt`), and
both keep the (t, d) tuned on the clean tuning split. Only the perturbed test meshes are new
work (`shapes.perturb`, cached like other geometry):

1. perturbed copies of the test meshes, over `jobs` workers, each stored in the geometry cache
   by the worker that made it (`bench.sample_store`) and kept as its record: the copies are
   loaded one at a time by the steps below, like the clean meshes of a run;
2. each unit's saliency of each perturbed mesh, stored as made under
   ``saliency/<method>/seed<s>/<mesh id>~<kind>@<level>.npy`` (a killed run keeps them);
3. mesh-major scoring (`bench.mesh_major`): each perturbed mesh's solver and GT fields built
   once for every unit;
4. one finished unit per (unit, perturbation), ``units/<unit>~<kind>@<level>.{csv,json}``,
   whose rows carry the clean mesh id and ``perturbation = kind@level``; results.csv is
   rebuilt with them, and run.json gains a ``robustness`` section (perturbations, seed, GT
   transfer distances and dropped points per perturbation).
"""
from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

from bench.cache import GeometryCache
from bench.config import RunConfig
from bench.executors import parallel_imap, parallel_map
from bench.mesh_evaluator import point_records, unit_rows
from bench.mesh_major import UnitRef, scores_per_unit
from bench.provenance import command_entry
from bench.runner import PreparedData, predict_all, prepare_data
from bench.sample_store import record_samples
from bench.store import RunStore
from methods.registry import create_method, get_spec, method_class, method_parameters
from shapes.perturb import SEPARATOR, Perturbation, PerturbedSample, perturb_sample


class RobustnessError(ValueError):
    """The run folder cannot be scored under perturbation (no finished run, no checkpoint)."""


def robust_unit_name(unit: str, perturbation: Perturbation) -> str:
    return f"{unit}{SEPARATOR}{perturbation.label}"


def _perturb_task(args) -> PerturbedSample:
    sample, perturbation, seed, cache = args
    perturbed = perturb_sample(sample.load(), perturbation, seed, cache)
    [record] = record_samples([perturbed.sample.load()], cache)
    return replace(perturbed, sample=record)


def perturbed_test_sets(data: PreparedData, perturbations: list[Perturbation], seed: int, *, jobs: int,
                        cache: GeometryCache | None) -> dict[Perturbation, list[PerturbedSample]]:
    """Perturbed copies of every test mesh, per perturbation (order of the test split); each
    copy's sample is its record (stored in `cache`; without one the record holds it)."""
    tasks = [(s, p, seed, cache) for p in perturbations for s in data.test]
    made = parallel_map(_perturb_task, tasks, jobs=jobs, desc=f"perturb {len(data.test)} test meshes "
                                                              f"x {len(perturbations)}")
    n = len(data.test)
    return {p: made[i * n:(i + 1) * n] for i, p in enumerate(perturbations)}


def recorded_options(record: dict) -> dict:
    """The options that rebuild a classical unit as it was made: its recorded options, plus the
    old value of every option added since (the class's `legacy_options` the record's
    method_config lacks) and the recorded value of every option whose default has changed since."""
    legacy = getattr(method_class(record["method"]), "legacy_options", {})
    made_with = record.get("method_config", {})
    defaults = {k: list(v) if isinstance(v, tuple) else v for k, v in method_parameters(record["method"]).items()}
    changed = {k: v for k, v in made_with.items() if k in defaults and v != defaults[k]}
    return {**{k: v for k, v in legacy.items() if k not in made_with}, **changed, **record["options"]}


def _predictor(store: RunStore, record: dict, device: str):
    name, seed = record["method"], record["seed"]
    if not get_spec(name).learned:
        return create_method(name, **recorded_options(record))
    checkpoint = store.checkpoint(name, seed)
    if not checkpoint.exists():
        raise RobustnessError(f"{checkpoint}: missing; the unit {record['unit']} cannot be scored without its "
                              f"trained model (rerun bench run to retrain it)")
    return method_class(name).load(checkpoint, device=device)


def _learned_predict_task(args) -> str:
    """Every map of one learned unit under one perturbation, in a worker process (one torch
    thread, as in training); returns the unit's robustness name."""
    root, record, device, samples, label = args
    store = RunStore(root)
    method = _predictor(store, record, device)
    predict_all(method, record["method"], record["options"], samples, store, record["seed"], jobs=1,
                desc=f"{record['method']} predict {label}")
    return f"{record['unit']}{SEPARATOR}{label}"


def clean_units(store: RunStore, info: dict) -> list[dict]:
    records = store.unit_records()
    order = [u for u in info.get("unit_order", []) if SEPARATOR not in u and u in records]
    if not order:
        raise RobustnessError(f"{store.root}: no finished unit to score; run bench run first")
    return [records[u] for u in order]


def run_robustness(run_dir: str | Path, perturbations: list[Perturbation], *, seed: int = 0, jobs: int = 1,
                   cache: GeometryCache | None = None, log=print) -> Path:
    """Score every finished unit of `run_dir` under each perturbation (resumable); returns results.csv."""
    store = RunStore(run_dir)
    if not store.has_record():
        raise RobustnessError(f"{store.record_path}: missing; run bench run --out {store.root} first")
    info = store.read_record()
    config = RunConfig.from_dict(info["config"])
    previous_seed = info.get("robustness", {}).get("seed")
    if previous_seed is not None and previous_seed != seed:
        raise RobustnessError(f"{store.root} holds robustness results for --perturb-seed {previous_seed}, not {seed}; "
                              f"choose another --out or delete its '~' units")
    units = clean_units(store, info)
    stage = {}
    start = time.perf_counter()
    data = prepare_data(config, cache=cache, jobs=jobs)
    sets = perturbed_test_sets(data, perturbations, seed, jobs=jobs, cache=cache)
    stage["perturb"] = time.perf_counter() - start
    log(f"robustness: {len(units)} unit(s) x {len(perturbations)} perturbation(s) x {len(data.test)} test meshes")
    todo = [(record, p) for record in units for p in perturbations
            if not store.is_done(robust_unit_name(record["unit"], p))]
    start = time.perf_counter()
    for record in [r for r in units if not get_spec(r["method"]).learned]:
        method = _predictor(store, record, config.device)
        for p in [p for r, p in todo if r is record]:
            predict_all(method, record["method"], recorded_options(record), [ps.sample for ps in sets[p]], store,
                        record["seed"], jobs=jobs, cache=cache, desc=f"{record['method']} predict {p.label}")
    learned = [(store.root, record, config.device, [ps.sample for ps in sets[p]], p.label)
               for record, p in todo if get_spec(record["method"]).learned]
    for record in {r["unit"]: r for r, p in todo if get_spec(r["method"]).learned}.values():
        _predictor(store, record, config.device)  # a missing checkpoint fails before any work starts
    for done in parallel_imap(_learned_predict_task, learned, jobs=min(jobs, max(1, len(learned))), chunksize=1,
                              desc=f"learned predictions, {len(learned)} (unit, perturbation) pairs"):
        log(f"{done}: predicted")
    stage["predict"] = time.perf_counter() - start
    start = time.perf_counter()
    for p in perturbations:
        pending = [r for r, q in todo if q == p]
        if not pending:
            continue
        frozen = [UnitRef(r["method"], r["seed"], r["extraction"]["top_percent"], r["extraction"]["min_separation"])
                  for r in pending]
        carried = [[_carried(ps, r) for r in pending] for ps in sets[p]]
        results = scores_per_unit([ps.sample for ps in sets[p]], frozen, config.eval, store.root, jobs=jobs,
                                  clean_points=carried)
        for record, unit_results in zip(pending, results, strict=True):
            _finish(store, config, record, p, sets[p], unit_results)
        log(f"{p.label}: scored {len(pending)} unit(s)")
    stage["score"] = time.perf_counter() - start
    path = store.rebuild_results(info.get("unit_order", []))
    _write_section(store, perturbations, seed, sets, stage)
    store.append_history(command_entry("robustness", perturbations=[p.label for p in perturbations], seed=seed,
                                       units_computed=sorted({robust_unit_name(r["unit"], p) for r, p in todo})))
    return path


def _carried(perturbed: PerturbedSample, record: dict):
    """The unit's clean detections of this mesh carried onto its perturbed copy (None in unit
    records written before detections were recorded: no repeatability rows then)."""
    points = record.get("predicted_points", {}).get(perturbed.clean_id)
    return None if points is None else perturbed.carry(points)


def _finish(store: RunStore, config: RunConfig, record: dict, p: Perturbation, perturbed: list[PerturbedSample],
            unit_results) -> None:
    name, seed, ext = record["method"], record["seed"], record["extraction"]
    rows = unit_rows(method=name, dataset=config.dataset, seed=seed, samples=[ps.sample for ps in perturbed],
                     results=unit_results, extraction=(ext["top_percent"], ext["min_separation"]),
                     perturbation=p.label, mesh_ids=[ps.clean_id for ps in perturbed])
    robust = {"unit": robust_unit_name(record["unit"], p), "clean_unit": record["unit"], "method": name,
              "seed": seed, "perturbation": p.label, "options": record["options"], "extraction": ext,
              "geodesic_backends_used": sorted({r.geodesic_backend for r in unit_results}),
              **point_records((ps.clean_id for ps in perturbed), unit_results)}
    store.finish_unit(robust["unit"], rows, robust)


def transfer_summary(perturbed: list[PerturbedSample]) -> dict:
    """How far the GT moved (normalised by sqrt(area)) and how much of it was lost, over a test set."""
    return {"transfer_max": max((ps.transfer_max for ps in perturbed), default=0.0),
            "transfer_mean": (sum(ps.transfer_mean for ps in perturbed) / len(perturbed)) if perturbed else 0.0,
            "gt_dropped": sum(ps.gt_dropped for ps in perturbed),
            "gt_kept": sum(len(ps.sample.gt_points) for ps in perturbed),
            "faces_mean": (sum(ps.sample.n_faces for ps in perturbed) / len(perturbed)) if perturbed else 0.0}


def _write_section(store: RunStore, perturbations, seed: int, sets, stage: dict) -> None:
    def add_section(fresh: dict) -> None:
        section = fresh.setdefault("robustness", {})
        section["seed"] = seed
        section.setdefault("perturbations", {})
        for p in perturbations:
            section["perturbations"][p.label] = transfer_summary(sets[p])
        section["stage_seconds"] = stage
    store.update_record(add_section)
