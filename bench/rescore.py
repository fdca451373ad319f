"""`bench rescore RUN_DIR`: every finished unit's rows recomputed from what the folder stores.

No method runs again and nothing is retuned: each clean unit's stored test saliency maps are
extracted with its recorded (t, d) and scored by the current metric code; a unit scored from
given points (`bench evaluate --kind points`) is scored from its recorded points. What this adds
to a run written before a metric existed is that metric's rows; what was there before comes
out the same (a test holds it to that). Each rescored unit's record gains an entry in its
``rescored`` list (when, which commit, rows before and after): appended, never overwritten.
Robustness units are rescored by `bench robustness` after their rows are removed (their
perturbed maps are stored, so that reruns no method either).
"""
from __future__ import annotations

import time
from datetime import datetime, timezone
from pathlib import Path

from bench.cache import GeometryCache
from bench.config import RunConfig
from bench.executors import parallel_map
from bench.external import score_points_task
from bench.mesh_evaluator import point_records, unit_rows
from bench.mesh_major import UnitRef, scores_per_unit
from bench.provenance import command_entry, git_state
from bench.runner import prepare_data
from bench.store import RunStore


def rescore_run(run_dir: str | Path, *, jobs: int = 1, cache: GeometryCache | None = None,
                log=print) -> tuple[Path, list[str], list[str]]:
    """Rescore every finished clean unit of `run_dir`; returns (results.csv, rescored units,
    units left as they were, each with the reason)."""
    store = RunStore(run_dir)
    info = store.read_record(fix="bench rescore needs a folder written by bench run")
    config = RunConfig.from_dict(info["config"])
    order = info.get("unit_order", [])
    records = store.unit_records()
    clean = [u for u in order if "~" not in u and u in records]
    data = prepare_data(config, cache=cache, jobs=jobs)
    from_maps, from_points, kept = [], [], []
    for unit in clean:
        record = records[unit]
        if record.get("extraction", {}).get("given_points"):
            points = record.get("predicted_points", {})
            missing = [s.mesh_id for s in data.test if s.mesh_id not in points]
            (kept.append(f"{unit} (no recorded points for {missing[0]})") if missing else from_points.append(unit))
            continue
        lacking = next((s.mesh_id for s in data.test
                        if store.load_saliency(record["method"], record["seed"], s.mesh_id, s.n_vertices) is None),
                       None)
        (kept.append(f"{unit} (saliency map of {lacking} missing or damaged)") if lacking else from_maps.append(unit))
    start = time.perf_counter()
    refs = [UnitRef(records[u]["method"], records[u]["seed"], records[u]["extraction"]["top_percent"],
                    records[u]["extraction"]["min_separation"]) for u in from_maps]
    scored = scores_per_unit(data.test, refs, config.eval, store.root, jobs=jobs) if refs else []
    results = dict(zip(from_maps, scored, strict=True))
    for unit in from_points:
        tasks = [(s, config.eval, records[unit]["predicted_points"][s.mesh_id]) for s in data.test]
        results[unit] = parallel_map(score_points_task, tasks, jobs=jobs, desc=f"rescore {unit} from its points")
    commit = git_state()
    for unit in from_maps + from_points:
        record = dict(records[unit])
        extraction = ("", "") if unit in from_points else (record["extraction"]["top_percent"],
                                                           record["extraction"]["min_separation"])
        rows = unit_rows(method=record["method"], dataset=config.dataset, seed=record["seed"], samples=data.test,
                         results=results[unit], extraction=extraction)
        before = store.unit_csv(unit).read_text().count("\n") - 1
        record.update(point_records((s.mesh_id for s in data.test), results[unit]))
        record["rescored"] = [*record.get("rescored", []), {
            "utc": datetime.now(timezone.utc).isoformat(timespec="seconds"), "git": commit,
            "rows_before": before, "rows_after": len(rows)}]
        store.finish_unit(unit, rows, record)
        log(f"{unit}: rescored, {before} -> {len(rows)} rows")
    store.update_record(lambda fresh: fresh.setdefault("rescores", []).append({
        "utc": datetime.now(timezone.utc).isoformat(timespec="seconds"), "git": commit,
        "units": from_maps + from_points, "kept": kept, "seconds": time.perf_counter() - start}))
    store.append_history(command_entry("rescore", units_computed=from_maps + from_points, kept=kept))
    return store.rebuild_results(order), from_maps + from_points, kept
