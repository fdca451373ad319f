"""Predictions made elsewhere: `bench evaluate` scores them under the suite's protocol, and
`bench export` writes a built-in unit's stored output in the same format.

A predictions folder holds one file per mesh id, named ``<mesh id>.npy`` or ``<mesh id>.txt``:

- ``--kind saliency`` (default): one value per vertex of the dataset's mesh ((V,) array, or V
  whitespace-separated numbers). The maps go through the shared extraction with (t, d) tuned on
  the run's tuning split exactly like a built-in method, so the folder must cover the tuning
  and the test meshes.
- ``--kind points``: the predicted points of a test mesh, scored as given: (K,) 0-based vertex
  ids (integers), or (K, 3) positions (one ``x y z`` per line) snapped to the nearest vertex,
  the snap distance (normalised by sqrt(area)) recorded. Only the test meshes are needed.

Every file is read and checked before anything is written (value count, NaN/inf, ids out of
range or repeated, mesh ids the dataset does not have, missing meshes, unreadable files);
the first problem is reported in one line naming the file. The result is one unit,
``<name>__seed0``, in a run folder in the standard format, so `bench report`, the paired
differences and `bench check` treat the name like any method; it can be added to an existing
run folder (its dataset, split and metric settings are used) or start a new one.
"""
from __future__ import annotations

import hashlib
import time
from pathlib import Path

import numpy as np

from bench.config import RunConfig
from bench.executors import parallel_map
from bench.mesh_evaluator import EvalParams, MeshEvaluator, point_records, unit_rows
from bench.provenance import command_entry, provenance
from bench.runner import PreparedData, evaluate_units, prepare_data, write_run_json
from bench.store import RunStore, read_json
from shapes.sample import Sample
from shapes.sample_record import SampleLike

KINDS = ("saliency", "points")
SUFFIXES = (".npy", ".txt")
SEED = 0


class PredictionError(ValueError):
    """A predictions folder or file that cannot be scored (the message names it)."""


def _read_array(path: Path) -> np.ndarray:
    try:
        if path.suffix == ".npy":
            return np.load(path, allow_pickle=False)
        return np.loadtxt(path, ndmin=1, dtype=np.float64)
    except (OSError, ValueError, EOFError) as exc:
        raise PredictionError(f"{path}: unreadable ({str(exc).strip().splitlines()[0][:120]})") from None


def prediction_files(folder: Path) -> dict[str, Path]:
    """{mesh id: file} of a predictions folder; PredictionError on a clash or an empty folder."""
    if not folder.is_dir():
        raise PredictionError(f"--predictions {folder}: not a folder")
    files: dict[str, Path] = {}
    for path in sorted(folder.iterdir()):
        if path.suffix not in SUFFIXES or not path.is_file():
            continue
        if path.stem in files:
            raise PredictionError(f"{path}: {files[path.stem].name} holds the same mesh id {path.stem!r}; keep one")
        files[path.stem] = path
    if not files:
        raise PredictionError(f"--predictions {folder}: no .npy or .txt files")
    return files


def check_saliency(path: Path, values: np.ndarray, sample: SampleLike) -> np.ndarray:
    values = np.asarray(values)
    if values.ndim != 1 or len(values) != sample.n_vertices:
        raise PredictionError(f"{path}: {values.size} values of shape {values.shape} for mesh {sample.mesh_id} "
                              f"with {sample.n_vertices} vertices (one per vertex expected)")
    if not np.issubdtype(values.dtype, np.number):
        raise PredictionError(f"{path}: values of type {values.dtype} are not numbers")
    values = values.astype(np.float64)
    if not np.isfinite(values).all():
        raise PredictionError(f"{path}: {int((~np.isfinite(values)).sum())} value(s) are NaN or infinite")
    return values


def check_points(path: Path, values: np.ndarray, sample: Sample) -> tuple[np.ndarray, np.ndarray | None]:
    """(K,) vertex ids and, for positions, (K,) snap distances / sqrt(area)."""
    values = np.asarray(values)
    if values.size == 0:
        return np.zeros(0, dtype=np.int64), None
    if not np.issubdtype(values.dtype, np.number) or not np.isfinite(values.astype(np.float64)).all():
        raise PredictionError(f"{path}: points must be finite numbers")
    if values.ndim == 2 and values.shape[1] == 3:
        from scipy.spatial import cKDTree

        distance, ids = cKDTree(sample.mesh.vertices).query(values.astype(np.float64))
        ids = np.asarray(ids, dtype=np.int64)
        snap = np.asarray(distance) / np.sqrt(sample.mesh.area)
    elif values.ndim == 1:
        if not np.all(values == np.round(values)):
            raise PredictionError(f"{path}: vertex ids must be integers (0-based); for positions write x y z per line")
        ids, snap = values.astype(np.int64), None
        bad = ids[(ids < 0) | (ids >= sample.mesh.n_vertices)]
        if len(bad):
            raise PredictionError(f"{path}: vertex id {int(bad[0])} out of range for mesh {sample.mesh_id} "
                                  f"(0..{sample.mesh.n_vertices - 1})")
    else:
        raise PredictionError(f"{path}: shape {values.shape}; expected K vertex ids or K x 3 positions")
    unique, counts = np.unique(ids, return_counts=True)
    if (counts > 1).any():
        raise PredictionError(f"{path}: vertex {int(unique[counts > 1][0])} appears {int(counts.max())} times"
                              + (" (positions snapped onto one vertex)" if snap is not None else ""))
    return ids, snap


def _shape_index(mesh_id: str) -> int | None:
    tail = mesh_id.rsplit("-", 1)[-1]
    return int(tail) if tail.isdigit() else None


def _size_hint(files: dict, missing: list[str]) -> str:
    """"; your files name synthetic shapes 0..29: pass --n-shapes 30" when the files are the shapes
    of a smaller synthetic set: every missing mesh lies past the largest index they name."""
    given = [index for index in map(_shape_index, files) if index is not None]
    absent = [index for index in map(_shape_index, missing) if index is not None]
    if not given or len(given) < len(files) or len(absent) < len(missing):
        return ""
    largest = max(given)
    if all(index > largest for index in absent):
        return (f"; your files name synthetic shapes 0..{largest}: pass --n-shapes {largest + 1} (and the data "
                f"seed they were made with)")
    return ""


def read_predictions(folder: Path, kind: str, data: PreparedData, every: dict[str, SampleLike]) -> dict:
    """Checked predictions {mesh id: array} for the meshes `kind` needs; nothing is written."""
    files = prediction_files(folder)
    unknown = [m for m in files if m not in every]
    if unknown:
        raise PredictionError(f"{files[unknown[0]]}: mesh id {unknown[0]!r} is not in the dataset"
                              + (f" (and {len(unknown) - 1} more unknown files)" if len(unknown) > 1 else ""))
    needed = (data.tune + data.test) if kind == "saliency" else data.test
    missing = [s.mesh_id for s in needed if s.mesh_id not in files]
    if missing:
        split = "tuning and test" if kind == "saliency" else "test"
        raise PredictionError(f"--predictions {folder}: no file for {len(missing)} of the {len(needed)} {split} "
                              f"meshes, e.g. {', '.join(missing[:5])} (files are <mesh id>.npy or .txt)"
                              + _size_hint(files, missing))
    out = {}
    for sample in needed:
        path = files[sample.mesh_id]
        values = _read_array(path)
        out[sample.mesh_id] = (check_saliency(path, values, sample) if kind == "saliency"
                               else check_points(path, values, sample.load()))
    return out


def folder_digest(folder: Path) -> str:
    digest = hashlib.sha256()
    for mesh_id, path in prediction_files(folder).items():
        digest.update(mesh_id.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def score_points_task(args):
    """(sample or record, params, points) -> the MeshResult of the given points (no extraction), in
    a worker (which loads the mesh)."""
    sample, params, points = args
    return MeshEvaluator(sample.load(), params).score_points(points)


def _target(out: Path, config: RunConfig | None):
    """(store, config, previous run.json or None): an existing folder's config wins."""
    store = RunStore(out)
    if store.has_record():
        info = store.read_record()
        return store, RunConfig.from_dict(info["config"]), info
    if config is None:
        raise PredictionError(f"{store.record_path}: missing; give --dataset (and its options) to start a new run "
                              f"folder")
    return store, config, None


def evaluate_predictions(folder: str | Path, *, name: str, kind: str, out: str | Path,
                         config: RunConfig | None = None, jobs: int = 1, cache=None, log=print) -> Path:
    """Score a predictions folder as unit ``<name>__seed0`` of run folder `out`; returns results.csv."""
    from methods.registry import REGISTRY

    folder = Path(folder)
    if kind not in KINDS:
        raise PredictionError(f"--kind must be one of {', '.join(KINDS)}, got {kind!r}")
    if name in REGISTRY or not name or any(c in name for c in "/\\~[]"):
        raise PredictionError(f"--name {name!r}: choose a label that is not a built-in method and has no / \\ ~ [ ]")
    store, config, info = _target(Path(out), config)
    unit = store.unit_name(name, SEED)
    digest = folder_digest(folder)
    if store.is_done(unit):
        recorded = read_json(store.unit_json(unit)).get("method_config", {}).get("sha256")
        if recorded != digest:
            raise PredictionError(f"{store.root} already holds {name} from other files; choose another --name")
        log(f"{unit}: already finished, kept")
        return store.results_path
    start = time.perf_counter()
    data = prepare_data(config, cache=cache, jobs=jobs)
    every: dict[str, SampleLike] = {s.mesh_id: s for s in data.fit + data.tune + data.test}
    predictions = read_predictions(folder, kind, data, every)
    source = {"external": True, "kind": kind, "predictions": str(folder.resolve()), "sha256": digest}
    if kind == "saliency":
        for mesh_id, values in predictions.items():
            store.save_saliency(name, SEED, mesh_id, values)
        work = {"method": name, "seed": SEED, "options": {}, "method_config": source,
                "times": {"fit_s": 0.0, "predict_s": time.perf_counter() - start, "predict_per_mesh_s": 0.0}}
        evaluate_units(config, data, store, [work], jobs)
    else:
        _finish_points(config, data, store, name, predictions, source, jobs)
    order = (info or {}).get("unit_order", [])
    order = [*order, unit] if unit not in order else order
    if info is None:
        write_run_json(store, config, data, {"provenance": provenance(), "jobs": jobs}, order, "finished")
    else:
        record = read_json(store.unit_json(unit))

        def add_unit(fresh: dict) -> None:
            fresh["unit_order"] = order
            fresh.setdefault("units", {})[unit] = {k: record[k] for k in ("method", "seed", "extraction", "times",
                                                                           "method_config", "geodesic_backends_used")
                                                   if k in record}
        store.update_record(add_unit)
    store.append_history(command_entry("evaluate", name=name, predictions_kind=kind, predictions=str(folder.resolve()),
                                       sha256=digest, units_computed=[unit]))
    log(f"{unit}: scored {len(data.test)} test meshes from {folder}")
    return store.rebuild_results(order)


def _finish_points(config: RunConfig, data: PreparedData, store: RunStore, name: str, predictions: dict,
                   source: dict, jobs: int) -> None:
    params: EvalParams = config.eval
    tasks = [(s, params, predictions[s.mesh_id][0]) for s in data.test]
    results = parallel_map(score_points_task, tasks, jobs=jobs, desc=f"score {name} points")
    rows = unit_rows(method=name, dataset=config.dataset, seed=SEED, samples=data.test, results=results)
    snaps = np.concatenate([predictions[s.mesh_id][1] for s in data.test
                            if predictions[s.mesh_id][1] is not None] or [np.zeros(0)])
    if len(snaps):
        source = {**source, "snap_max": float(snaps.max()), "snap_mean": float(snaps.mean())}
    record = {"unit": store.unit_name(name, SEED), "method": name, "seed": SEED, "options": {},
              "method_config": source, "extraction": {"given_points": True},
              "geodesic_backends_used": sorted({r.geodesic_backend for r in results}),
              "times": {"fit_s": 0.0, "predict_s": 0.0},
              **point_records((s.mesh_id for s in data.test), results)}
    store.finish_unit(record["unit"], rows, record)


def export_meshes(run_dir: str | Path, *, to: str | Path, cache=None) -> int:
    """Write the run's tuning and test meshes as ``<mesh id>.obj`` (vertex order kept: the ids
    a predictions folder refers to); returns the number of files."""
    import trimesh

    store = RunStore(run_dir)
    info = store.read_record()
    data = prepare_data(RunConfig.from_dict(info["config"]), cache=cache)
    target = Path(to)
    target.mkdir(parents=True, exist_ok=True)
    for sample in data.tune + data.test:
        loaded = sample.load().mesh
        mesh = trimesh.Trimesh(loaded.vertices, loaded.faces, process=False)
        (target / f"{sample.mesh_id}.obj").write_text(trimesh.exchange.obj.export_obj(mesh, digits=17))
    return len(data.tune) + len(data.test)


def export_unit(run_dir: str | Path, *, method: str, seed: int = 0, to: str | Path, kind: str = "saliency") -> int:
    """Write a unit's stored saliency of the tuning and test meshes (or its test points) as a
    predictions folder; returns the number of files."""
    store = RunStore(run_dir)
    info = store.read_record()
    unit = store.unit_name(method, seed)
    if not store.is_done(unit):
        raise PredictionError(f"{store.root}: no finished unit {unit}")
    target = Path(to)
    target.mkdir(parents=True, exist_ok=True)
    split = info.get("split", {})
    if kind == "points":
        points = read_json(store.unit_json(unit)).get("predicted_points", {})
        for mesh_id, ids in points.items():
            np.savetxt(target / f"{mesh_id}.txt", np.asarray(ids, dtype=np.int64), fmt="%d")
        return len(points)
    count = 0
    for mesh_id in [*split.get("tune_ids", []), *split.get("test_ids", [])]:
        path = store.saliency_path(method, seed, mesh_id)
        if not path.exists():
            raise PredictionError(f"{path}: missing; rerun the bench run command to remake it")
        (target / f"{mesh_id}.npy").write_bytes(path.read_bytes())
        count += 1
    return count
