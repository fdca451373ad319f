"""`bench run`: the grid of units (method x seed) over one dataset, resumable.

Data flow (docs/architecture.md): dataset -> split (train / test) -> the tuning split carved from
train once per run -> method.fit(train minus tuning) -> method.predict(mesh) -> stored
saliency of the tuning and test meshes -> (t, d) tuned on the tuning split by grid search
-> extraction and metrics on test -> long results table + run.json.

Order of work: the classical units' maps, then their mesh-major evaluation (`bench.mesh_major`:
each mesh's solver built once for all of them) and their records; then the learned units,
trained `jobs` at a time in worker processes, and their mesh-major evaluation. Stage wall
times go to run.json's `stage_seconds`.

The tuning split is the same for every method and seed, and no learned method is fitted on
it: it selects the checkpoint of learned methods (their validation F1 is the tuned F1 of the
(t, d) grid on it) and then the (t, d) of every method. [suite choice, `RunConfig.tuning_fraction`]
"""
from __future__ import annotations

import time
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench.cache import GeometryCache
from bench.config import RunConfig, flatten_dict
from bench.executors import parallel_imap
from bench.mesh_evaluator import EvalParams, point_records, unit_rows
from bench.mesh_major import UnitRef, grids_per_unit, scores_per_unit
from bench.progress import progress
from bench.provenance import command_entry, provenance
from bench.sample_store import record_samples
from bench.store import RunStore
from bench.validation_views import counts_since, resident_budget, set_resident_budget, validation_view, view_counts
from methods.plugins import plugin_identity
from methods.registry import create_method, get_spec
from metrics.tuning import MAX_EXTENSIONS, choose_extraction, extended_axes, on_hard_bound
from shapes.catalog import iter_samples
from shapes.sample_record import LazySamples, SampleLike, SampleRecord
from shapes.splits import stratified_split, tuning_split

_FINGERPRINTS: dict[str, str] = {}


def code_fingerprint(name: str) -> str:
    """SHA-256 over the code a classical method's output depends on: the geometry package,
    methods/base.py and the method's own module. Any change there is a cache miss."""
    if name not in _FINGERPRINTS:
        import hashlib
        import inspect

        from methods.registry import method_class

        root = Path(__file__).resolve().parent.parent
        source = inspect.getsourcefile(method_class(name))
        assert source is not None  # a registered class is defined in a .py file
        files = sorted((root / "geometry").rglob("*.py")) + [root / "methods" / "base.py", Path(source)]
        digest = hashlib.sha256()
        for path in files:
            digest.update(path.name.encode())
            digest.update(path.read_bytes())
        _FINGERPRINTS[name] = digest.hexdigest()
    return _FINGERPRINTS[name]


class RunFolderMismatch(ValueError):
    """The output folder holds a run with a different configuration."""


class UnitFailed(RuntimeError):
    """A unit of the run raised; the others were finished."""


def classical_saliency(name: str, options: dict, mesh, cache: GeometryCache | None) -> np.ndarray:
    """A classical method's saliency, cached on disk by method, config, mesh and code version; a
    method that declares `memoises` also keeps its own intermediates in the cache (`methods.memo`)."""
    method = create_method(name, **options)
    if cache is None:
        return method.predict(mesh)

    def predict() -> dict:
        return {"saliency": method.predict(mesh, memo=cache) if getattr(method, "memoises", False)
                else method.predict(mesh)}

    key = {"operator": "saliency", "method": name, "config": method.config(), "mesh": mesh.content_hash,
           "code": code_fingerprint(name)}
    return cache.get_or_compute(key, predict)["saliency"]


def _predict_task(args):
    name, options, sample, cache = args
    return classical_saliency(name, options, sample.load().mesh, cache)


def limit_per_category(samples: list[SampleRecord], limit: int | None) -> list[SampleRecord]:
    """At most `limit` samples, taken round-robin over categories (deterministic)."""
    if limit is None or len(samples) <= limit:
        return samples
    by_cat: dict[str, list[SampleRecord]] = {}
    for s in samples:
        by_cat.setdefault(s.category, []).append(s)
    out: list[SampleRecord] = []
    i = 0
    while len(out) < limit:
        for cat in sorted(by_cat):
            if i < len(by_cat[cat]) and len(out) < limit:
                out.append(by_cat[cat][i])
        i += 1
    return sorted(out, key=lambda s: (s.category, s.mesh_id))


@dataclass
class PreparedData:
    """The run's splits as sample records (`shapes.sample_record`): each mesh is loaded where a
    step needs it, from the geometry cache (`bench.sample_store`), one at a time."""

    fit: list[SampleRecord]  # what learned methods are trained on: train minus the tuning split
    tune: list[SampleRecord]  # the tuning split: checkpoint selection and (t, d) of every method
    test: list[SampleRecord]
    split_record: dict


# [suite choice] a split smaller than this is flagged: a mean F1 over fewer meshes has a bootstrap CI
# tenths wide, and (t, d) or a checkpoint chosen on it follows single meshes
MIN_SPLIT_MESHES = 10


class SmallSplitWarning(UserWarning):
    """A tuning or test split too small for its numbers to mean much (`MIN_SPLIT_MESHES`)."""


def prepare_data(config: RunConfig, cache: GeometryCache | None = None, jobs: int = 1) -> PreparedData:
    """The dataset's labelled samples, split (train / test, the tuning split carved from train,
    `limit` per split) as records: the samples are walked once, each stored in `cache` and let
    go (`bench.sample_store`; without a cache the records hold them)."""
    def generate(fn, items):
        return parallel_imap(fn, items, jobs=jobs, desc=f"{config.dataset} shapes")

    seen = 0

    def labelled_only(samples):
        nonlocal seen
        for sample in samples:
            seen += 1
            if len(sample.gt_points):
                yield sample

    samples = iter_samples(config.dataset, data_root=config.data_root, n_shapes=config.n_shapes,
                           seed=config.data_seed, cache=cache, progress=progress, map_fn=generate)
    labelled = record_samples(labelled_only(samples), cache)
    if not labelled:
        where = f" in {config.data_root}" if config.data_root else ""
        raise ValueError(f"dataset {config.dataset!r}: none of the {seen} meshes{where} has ground-truth "
                         f"points" + (" (a folder dataset reads <mesh>.pid files beside the meshes)"
                                      if config.dataset == "folder" else ""))
    split = stratified_split(labelled, seed=config.split_seed)
    train = limit_per_category(split["train"], config.limit)
    test = limit_per_category(split["test"], config.limit)
    fit, tune = tuning_split(train, seed=config.split_seed, fraction=config.tuning_fraction)
    if not tune:
        raise ValueError(f"dataset {config.dataset!r}: {len(train)} training meshes leave no tuning split "
                         f"(--tuning-fraction {config.tuning_fraction:g})")
    small = {name: len(part) for name, part in (("tuning", tune), ("test", test)) if len(part) < MIN_SPLIT_MESHES}
    if small:
        warnings.warn(f"{config.dataset}: " + " and ".join(f"the {k} split has {n} mesh{'es' if n != 1 else ''}"
                                                         for k, n in small.items())
                      + f": below {MIN_SPLIT_MESHES}, the chosen (t, d), checkpoints and CIs mean little (more "
                        f"--n-shapes, or a larger --tuning-fraction)", SmallSplitWarning, stacklevel=2)
    record = {"seed": config.split_seed, "n_train": len(train), "n_fit": len(fit), "n_tune": len(tune),
              "n_test": len(test), "tuning_fraction": config.tuning_fraction,
              "tune_ids": [s.mesh_id for s in tune], "test_ids": [s.mesh_id for s in test]}
    return PreparedData(fit=fit, tune=tune, test=test, split_record=record)


def method_options(config: RunConfig, name: str, seed: int) -> dict:
    """A unit's options: its seed, the calibrated options of its loss or, with the per-network
    choice, its own (`bench.calibrate`, when the run has a calibration file), then its
    --option values."""
    spec = get_spec(name)
    calibrated: dict = {}
    if spec.learned:
        assert spec.loss is not None  # every learned method names its loss
        calibrated = config.calibrated_options(spec.name, spec.loss)
    options = {"seed": seed, **calibrated, **config.method_options.get(name, {})}
    if spec.learned:
        options.setdefault("profile", config.profile)
        options.setdefault("device", config.device)
    return options


def predict_all(method, name: str, options: dict, samples: Sequence[SampleLike], store: RunStore, seed: int, *,
                jobs: int, desc: str, cache: GeometryCache | None = None) -> list[np.ndarray]:
    """Saliency of every sample (records or samples), reusing stored maps; each new map is stored
    at once. Each mesh is loaded for its prediction alone (in the worker that predicts it).

    Every map goes through its float32 stored form, so a resumed run evaluates exactly the
    numbers an uninterrupted run does.
    """
    out: list[np.ndarray | None] = [store.load_saliency(name, seed, s.mesh_id, s.n_vertices) for s in samples]
    missing = [i for i, v in enumerate(out) if v is None]
    if missing:
        results: Iterable[tuple[int, Any]]
        if method.needs_training:
            results = ((i, method.predict(samples[i].load().mesh)) for i in progress(missing, desc=desc))
        else:
            # chunks of one, consumed lazily: each map is stored as soon as it exists
            maps = parallel_imap(_predict_task, [(name, options, samples[i], cache) for i in missing],
                                 jobs=jobs, desc=desc, chunksize=1)
            results = zip(missing, maps, strict=True)
        for i, saliency in results:
            saliency = np.asarray(saliency, dtype=np.float64)
            if saliency.shape != (samples[i].n_vertices,) or not np.isfinite(saliency).all():
                raise ValueError(f"method {name!r} returned an invalid saliency for {samples[i].mesh_id}: "
                                 f"shape {saliency.shape}, finite={bool(np.isfinite(saliency).all())}")
            store.save_saliency(name, seed, samples[i].mesh_id, saliency)
            out[i] = saliency.astype(np.float32).astype(np.float64)
    return out  # type: ignore[return-value]


class TunedF1Score:
    """maps (one (V,) saliency per sample) -> mean F1 at the best (t, d) cell of the grid: the
    validation metric of learned methods, the same number the tuning step maximises.

    Each tuning mesh is scored through its `bench.validation_views.ValidationView`, built once
    per process and kept for every round. Decomposable for data-parallel training: `per_mesh`
    scores one validation map (its (t, d) grid), `combine` turns every mesh's grid into the
    number, so each rank scores its share.
    """

    def __init__(self, samples: Sequence[SampleLike], params: EvalParams) -> None:
        self.samples, self.params = samples, params
        self._counts_before = view_counts()

    def per_mesh(self, index: int, saliency: np.ndarray) -> dict:
        view = validation_view(self.samples[index], self.params)
        return view.grid_f1(np.asarray(saliency, np.float32).astype(np.float64))

    def combine(self, grids: list[dict]) -> float:
        return choose_extraction(f1_per_mesh=grids).tuned_f1

    def __call__(self, maps: list[np.ndarray]) -> float:
        return self.combine([self.per_mesh(i, m) for i, m in enumerate(maps)])

    def counts(self) -> dict:
        """Distance fields read from the views / solved and solvers built by this score's rounds,
        in this process, and the memory of the kept fields at the end."""
        return counts_since(self._counts_before, view_counts())


def produce_maps(config: RunConfig, data: PreparedData, store: RunStore, name: str, seed: int, jobs: int,
                 cache: GeometryCache | None = None) -> dict:
    """Fit a unit and store its saliency maps of the tuning and test meshes; returns what its
    record needs (options, method config, fit and predict times, training summary)."""
    options = method_options(config, name, seed)
    method = create_method(name, **options)
    times = {}
    start = time.perf_counter()
    if method.needs_training:
        method.fit(LazySamples(data.fit), seed=seed, workdir=store.model_dir(name, seed),
                   validation=LazySamples(data.tune), val_score=TunedF1Score(data.tune, config.eval))
    else:
        method.fit(LazySamples(data.fit), seed=seed)
    times["fit_s"] = time.perf_counter() - start
    start = time.perf_counter()
    n_maps = 0
    for split, samples in (("tuning split", data.tune), ("test", data.test)):
        n_maps += len(predict_all(method, name, options, samples, store, seed, jobs=jobs, cache=cache,
                                  desc=f"{name} predict {split}"))
    times["predict_s"] = time.perf_counter() - start
    times["predict_per_mesh_s"] = times["predict_s"] / max(1, n_maps)
    work = {"method": name, "seed": seed, "options": options, "method_config": method.config(), "times": times}
    identity = plugin_identity(get_spec(name))
    if identity is not None:
        work["plugin"] = identity
    summary = getattr(method, "training_summary", None)
    if summary:
        training = {k: summary.get(k) for k in ("steps", "max_steps", "best_step", "best_metric", "stop_reason",
                                                "lr_drops", "n_train", "n_val", "first_losses",
                                                "first_grad_norms", "in_region_share", "validation",
                                                "gradients", "capacity")}
        training["best_val_f1"] = training.pop("best_metric")
        if "compiled_step" in summary:  # the backend its training steps ran through (methods.learning.compiled)
            training["compiled_step"] = summary["compiled_step"]
        work["training"] = training
    return work


def _learned_unit_task(args) -> dict:
    """`produce_maps` of one learned unit in a worker process; a failure comes back as a value
    so that the other units still finish."""
    config, data, root, name, seed, trainings = args
    set_resident_budget(resident_budget(trainings))
    try:
        return produce_maps(config, data, RunStore(root), name, seed, jobs=1)
    except Exception as exc:  # noqa: BLE001 - reported by the parent, naming the unit
        import traceback

        # a diverged training or a bad option explains itself; anything else is a bug: keep its trace
        explained = isinstance(exc, (FloatingPointError, ValueError))
        return {"method": name, "seed": seed, "error": str(exc) if explained else f"{type(exc).__name__}: {exc}",
                "traceback": None if explained else traceback.format_exc()}


def tune_units(samples: Sequence[SampleLike], units: list[UnitRef], params: EvalParams, root: Path, jobs: int):
    """(t, d) of every unit on the tuning split, mesh by mesh, with the grid-edge rule
    (`metrics.tuning.extended_axes`) when `params.extend_grid`: units whose choice lies on an
    open edge are tuned again on their grown grid until it is interior or on a hard bound.
    Returns (choices, final (t axis, d axis) per unit, extensions per unit)."""
    grids = grids_per_unit(samples, units, params, root, jobs=jobs)
    tuned = [choose_extraction(f1_per_mesh=g) for g in grids]
    axes = [(tuple(params.top_percents), tuple(params.separations))] * len(units)
    extensions = [0] * len(units)
    for _ in range(MAX_EXTENSIONS if params.extend_grid else 0):
        grow = []
        for i in range(len(units)):
            grown = extended_axes(*axes[i], tuned[i])
            if grown is not None:
                grow.append((i, grown))
        if not grow:
            break
        refs = [UnitRef(units[i].method, units[i].seed, top_percents=t, separations=d) for i, (t, d) in grow]
        for (i, grown), grid in zip(grow, grids_per_unit(samples, refs, params, root, jobs=jobs), strict=True):
            axes[i], tuned[i], extensions[i] = grown, choose_extraction(f1_per_mesh=grid), extensions[i] + 1
    return tuned, axes, extensions


def evaluate_units(config: RunConfig, data: PreparedData, store: RunStore, works: list[dict], jobs: int) -> list[dict]:
    """Tune (t, d) of every unit on the tuning split and score the test split, mesh by mesh
    (`bench.mesh_major`), then finish each unit (rows + record); returns the records."""
    params = config.eval
    units = [UnitRef(w["method"], w["seed"]) for w in works]
    start = time.perf_counter()
    tuned, axes, extensions = tune_units(data.tune, units, params, store.root, jobs)
    tune_s = time.perf_counter() - start
    start = time.perf_counter()
    frozen = [UnitRef(u.method, u.seed, t.top_percent, t.min_separation) for u, t in zip(units, tuned, strict=True)]
    results = scores_per_unit(data.test, frozen, params, store.root, jobs=jobs)
    score_s = time.perf_counter() - start
    records = []
    for work, choice, axis, grown, unit_results in zip(works, tuned, axes, extensions, results, strict=True):
        name, seed = work["method"], work["seed"]
        rows = unit_rows(method=name, dataset=config.dataset, seed=seed, samples=data.test, results=unit_results,
                         extraction=(choice.top_percent, choice.min_separation))
        # tuning and scoring are shared by the units evaluated together: each records its share
        times = {**work["times"], "tune_s": tune_s / len(works), "score_s": score_s / len(works),
                 "evaluated_with_units": len(works)}
        record = {"unit": store.unit_name(name, seed), "method": name, "seed": seed, "options": work["options"],
                  "method_config": work["method_config"],
                  "extraction": {"top_percent": choice.top_percent, "min_separation": choice.min_separation,
                                 "tune_f1": choice.tuned_f1, "grid_f1": choice.grid_f1,
                                 "top_percents": list(axis[0]), "separations": list(axis[1]),
                                 "grid_extensions": grown, "on_hard_bound": on_hard_bound(choice)},
                  "geodesic_backends_used": sorted({r.geodesic_backend for r in unit_results}), "times": times,
                  **point_records((s.mesh_id for s in data.test), unit_results)}
        for key in ("training", "plugin"):
            if key in work:
                record[key] = work[key]
        store.finish_unit(record["unit"], rows, record)
        records.append(record)
    return records


# Seconds per optimizer step of each network at the quick profile (1,024 points, batch 4, one
# thread; methods/learning/config.py): only the order in which trainings start depends on them.
# MeshCNN (2,250 edges per mesh): 1.7 x DGCNN's, timed side by side (0.38 s against 0.22 s, batches
# of four 10,240-face meshes on a loaded machine)
STEP_SECONDS = {"schellingformer": 0.21, "dgcnn": 0.26, "pointnet2": 0.08, "meshcnn": 0.44}


def longest_first(units: list[tuple[str, int]]) -> list[tuple[str, int]]:
    """Learned units in the order their trainings start: the costliest network first (ties in
    the given order), so that the last training to start is a short one and no worker idles
    while another finishes a long one. Each unit trains alone in its process: the order
    changes no number."""
    return sorted(units, key=lambda unit: -STEP_SECONDS.get(get_spec(unit[0]).architecture or "", 0.0))


def produce_all_maps(config: RunConfig, data: PreparedData, store: RunStore, pending: list[tuple[str, int]], *,
                     jobs: int, cache: GeometryCache | None, log=print) -> tuple[list[dict], list[dict]]:
    """Maps of every pending unit: classical ones in turn (their meshes over `jobs` workers),
    then the learned ones, up to `jobs` trainings at once (`longest_first`), one process and one
    torch thread each (so each trains exactly as it would alone). Returns (works, failures)."""
    works, failures = [], []
    for name, seed in pending:
        if not get_spec(name).learned:
            start = time.perf_counter()
            works.append(produce_maps(config, data, store, name, seed, jobs, cache))
            log(f"{store.unit_name(name, seed)}: maps in {time.perf_counter() - start:.1f} s")
    learned = longest_first([(name, seed) for name, seed in pending if get_spec(name).learned])
    at_once = max(1, min(jobs, len(learned)))
    tasks = [(config, data, store.root, name, seed, at_once) for name, seed in learned]
    for work in parallel_imap(_learned_unit_task, tasks, jobs=min(jobs, len(tasks)), chunksize=1,
                              desc=f"train {len(tasks)} learned unit(s), {min(jobs, len(tasks))} at a time",
                              resources={"gpu": config.device == "cuda"}):
        unit = store.unit_name(work["method"], work["seed"])
        if "error" in work:
            log(f"{unit}: FAILED: {work['error']}")
            failures.append(work)
        else:
            log(f"{unit}: trained and predicted in {work['times']['fit_s'] + work['times']['predict_s']:.1f} s")
            works.append(work)
    return works, failures


def write_run_json(store: RunStore, config: RunConfig, data: PreparedData, meta: dict, unit_order: list[str],
                   status: str) -> None:
    records = store.unit_records()
    units = {u: {k: records[u][k] for k in ("method", "seed", "extraction", "times", "method_config",
                                            "geodesic_backends_used", "training", "plugin") if k in records[u]}
             for u in unit_order if u in records}
    store.write_record({
        "status": status, "config": config.as_dict(), "split": data.split_record, "units": units,
        "unit_order": unit_order, **meta})


def _plugin_changed(store: RunStore, name: str, seed: int, log) -> bool:
    """A plugin unit whose plugin may not be the one that computed what the folder holds of it
    (`methods.plugins.plugin_identity`: distribution version and source hashes): a finished unit
    recorded with another identity (logged), or an unfinished one, whose stored maps and
    checkpoints carry no identity at all. True: the caller discards what the folder holds."""
    identity = plugin_identity(get_spec(name))
    if identity is None:
        return False
    if not store.is_done(store.unit_name(name, seed)):
        return True
    recorded = (store.read_unit(store.unit_name(name, seed)) or {}).get("plugin")
    if recorded == identity:
        return False
    log(f"{store.unit_name(name, seed)}: computed by another version of its plugin "
        f"({(recorded or {}).get('version')}, source {str((recorded or {}).get('source_sha256'))[:12]} -> "
        f"{identity['version']}, source {str(identity['source_sha256'])[:12]}); computed again")
    return True


def check_resumable(store: RunStore, config: RunConfig, previous_record: dict | None) -> None:
    """Refuse to mix a run folder's finished units with a different configuration."""
    if previous_record is None:
        return
    previous = RunConfig.from_dict(previous_record["config"])
    if previous.comparable() != config.comparable():
        old, new = flatten_dict(previous.comparable()), flatten_dict(config.comparable())
        changed = sorted(f"{k}: {old.get(k)!r} -> {new.get(k)!r}" for k in set(old) | set(new)
                         if old.get(k) != new.get(k))
        raise RunFolderMismatch(f"{store.root} holds a run with a different configuration (differs in: "
                                f"{', '.join(changed)}); choose another --out or delete the folder")


def run(config: RunConfig, out: str | Path, *, jobs: int = 1, cache: GeometryCache | None = None,
        log=print) -> Path:
    """Run (or resume) every unit of the config into `out`; returns the results.csv path."""
    store = RunStore(out)
    store.root.mkdir(parents=True, exist_ok=True)
    previous = store.read_record(fix="move it away to rebuild it from units/ (the configuration "
                                     "check against the finished units is then skipped)"
                                 ) if store.has_record() else None
    check_resumable(store, config, previous)
    meta: dict[str, Any] = {"provenance": provenance(), "jobs": jobs}
    unit_order = [store.unit_name(m, s) for m in config.methods for s in config.seeds]
    if previous is not None:
        meta["provenance"]["resumed_from"] = previous.get("provenance", {}).get("started_utc")
        old_order = previous.get("unit_order", [])
        unit_order = old_order + [u for u in unit_order if u not in old_order]
    start = time.perf_counter()
    data = prepare_data(config, cache=cache, jobs=jobs)
    meta["stage_seconds"] = {"prepare_data": time.perf_counter() - start}
    write_run_json(store, config, data, meta, unit_order, "running")
    log(f"{config.dataset}: {len(data.fit)} train + {len(data.tune)} tuning / {len(data.test)} test meshes "
        f"-> {store.root}")
    pending = []
    for name in config.methods:
        for seed in config.seeds:
            unit = store.unit_name(name, seed)
            if _plugin_changed(store, name, seed, log):
                store.discard_unit(name, seed)
            if store.is_done(unit):
                log(f"{unit}: already finished, kept")
            else:
                pending.append((name, seed))
    store.append_history(command_entry("run", dataset=config.dataset, methods=list(config.methods),
                                       seeds=list(config.seeds),
                                       units_computed=[store.unit_name(n, s) for n, s in pending]))
    # classical units first, evaluated and finished before any training starts, so that a
    # long training never holds back (or risks) their results; then the learned ones
    failures = []
    groups = {"classical": [p for p in pending if not get_spec(p[0]).learned],
              "learned": [p for p in pending if get_spec(p[0]).learned]}
    for label, group in groups.items():
        start = time.perf_counter()
        works, failed = produce_all_maps(config, data, store, group, jobs=jobs, cache=cache, log=log)
        meta["stage_seconds"][f"{label}_maps"] = time.perf_counter() - start
        failures += failed
        if works:
            start = time.perf_counter()
            records = evaluate_units(config, data, store, works, jobs)
            meta["stage_seconds"][f"{label}_evaluation"] = time.perf_counter() - start
            store.rebuild_results(unit_order)
            write_run_json(store, config, data, meta, unit_order, "running")
            log(f"evaluated {len(records)} unit(s) mesh by mesh in {time.perf_counter() - start:.1f} s")
            for record in records:
                ext = record["extraction"]
                log(f"{record['unit']}: t={ext['top_percent']:g}%, d={ext['min_separation']:g}, "
                    f"tuning F1 {ext['tune_f1']:.3f}")
    if failures:
        for failure in failures:
            if failure["traceback"]:
                log(failure["traceback"])
        names = ", ".join(store.unit_name(f["method"], f["seed"]) for f in failures)
        raise UnitFailed(f"{failures[0]['error']}; finished units are kept (failed: {names}; the same command "
                         f"retries them)")
    path = store.rebuild_results(unit_order)
    write_run_json(store, config, data, meta, unit_order, "finished")
    return path

