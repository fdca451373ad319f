"""The Python API: load a run folder, predict with a registered method, score against ground truth,
and the paired difference of two methods, all through the code paths `bench` itself uses.

    from bench import load_run, predict, score, paired_difference

Meshes may be given as a `trimesh.Trimesh`, a path to an OBJ/OFF/PLY/STL file, the suite's own
`geometry.mesh.Mesh`, or a `shapes.sample.Sample` (a mesh with its ground truth). A path or a
trimesh is validated and repaired like every mesh the suite reads (`geometry.io`): duplicate
vertices merged, degenerate faces and unreferenced vertices dropped. Vertex ids and per-vertex
arrays going in and coming out are always in the indexing of the mesh as given (a file's own
vertex order), never that of the repaired copy.

Heavy imports (pandas, the metric and method modules, torch for learned methods) happen inside
the functions, so `import bench` stays cheap.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover - types only
    import pandas as pd

    from bench.mesh_evaluator import EvalParams
    from bench.run_record import RunRecord, UnitRecord
    from geometry.mesh import Mesh
    from metrics.paired import PairedDifference
    from shapes.sample import Sample

# The extraction `bench predict` uses without a run: keep the top 2% of vertices as candidates,
# accept them greedily at least 0.1 x sqrt(area) apart (the protocol's default grid holds both).
DEFAULT_TOP_PERCENT = 2.0
DEFAULT_MIN_SEPARATION = 0.1


# ---------------------------------------------------------------- run folders


@dataclass(frozen=True)
class Run:
    """A run folder as `bench run` (or `bench evaluate`) left it; see `load_run`.

    Attributes:
        root: the folder.
        results: the long results table (results.csv): one row per method, seed, test mesh,
            metric (and perturbation); columns `bench.store.RESULT_COLUMNS`.
        record: run.json as a typed `bench.run_record.RunRecord` (config, split, units,
            provenance, history, status).
    """

    root: Path
    results: pd.DataFrame = field(repr=False)
    record: RunRecord = field(repr=False)

    @property
    def config(self) -> dict:
        """run.json's ``config``: dataset, methods, seeds, split, ``eval`` (the metric)."""
        return self.record.config

    @property
    def provenance(self) -> dict:
        """run.json's ``provenance``: git commit and dirty flag, package versions, float kernels,
        command line, start time."""
        return self.record.provenance

    @property
    def units(self) -> dict[str, UnitRecord]:
        """{"<method>__seed<k>": `bench.run_record.UnitRecord`} of the finished units."""
        return self.record.units

    @property
    def methods(self) -> list[str]:
        """The methods with rows in `results`, in the run's order."""
        present = list(dict.fromkeys(self.results["method"]))
        return [m for m in dict.fromkeys([*self.record.methods, *present]) if m in present]

    @property
    def history(self) -> list[dict]:
        """run.json's ``history``: one entry per command that wrote to the folder, oldest first."""
        return list(self.record.history or [])

    @property
    def eval_params(self) -> EvalParams:
        """The run's metric settings (tolerance, normaliser, geodesics, bootstrap)."""
        from bench.config import RunConfig

        return RunConfig.from_dict(self.config).eval

    def unit(self, method: str, seed: int = 0) -> UnitRecord:
        """run.json's record of one finished unit; ValueError naming the finished ones when absent."""
        from bench.store import RunStore

        name = RunStore.unit_name(method, seed)
        if name not in self.units:
            raise ValueError(f"{self.root}: no finished unit {name} (finished: {', '.join(self.units) or 'none'})")
        return self.units[name]

    def extraction(self, method: str, seed: int = 0) -> tuple[float, float]:
        """(t, d) the run chose for `method` at `seed` on its tuning split: top percent and minimum
        separation (times the normaliser); ValueError for a unit scored from given points."""
        unit = self.unit(method, seed)
        if unit.extraction.get("given_points") or unit.top_percent is None or unit.min_separation is None:
            raise ValueError(f"{self.root}: {method} (seed {seed}) was scored from given points: it has no (t, d)")
        return unit.top_percent, unit.min_separation

    def saliency(self, method: str, mesh_id: str, seed: int = 0) -> np.ndarray:
        """(V,) float64 the stored saliency map of `method` on test or tuning mesh `mesh_id`, as the
        run scored it; ValueError when the folder holds none."""
        from bench.store import RunStore

        store = RunStore(self.root)
        values = store.load_saliency(method, seed, mesh_id, None, warn=False)
        if values is None:
            raise ValueError(f"{store.saliency_path(method, seed, mesh_id)}: no stored saliency map of {method} "
                             f"(seed {seed}) on mesh {mesh_id!r}, or a damaged one")
        return values

    def checkpoint(self, method: str, seed: int = 0) -> Path | None:
        """The best checkpoint a learned unit stored, or None."""
        from bench.store import RunStore

        path = RunStore(self.root).checkpoint(method, seed)
        return path if path.is_file() else None

    def test_samples(self, *, cache_dir: str | Path | None = None) -> list[Sample]:
        """The run's test meshes with their ground truth, rebuilt from its dataset and split config
        (the meshes its results.csv rows score), in split order."""
        from bench.cache import GeometryCache
        from bench.config import RunConfig
        from bench.runner import prepare_data

        cache = GeometryCache(cache_dir) if cache_dir is not None else GeometryCache()
        return [record.load() for record in prepare_data(RunConfig.from_dict(self.config), cache=cache).test]


def load_run(run_dir: str | Path) -> Run:
    """Read a run folder: its results as a DataFrame, its config, provenance and unit records.

    Args:
        run_dir: a folder written by `bench run` (run.json and results.csv).
    Returns:
        A `Run`; nothing is recomputed.
    Raises:
        ValueError: the folder does not exist, or its run.json / results.csv is missing or damaged.
    """
    from bench.store import RunStore, load_results

    store = RunStore(run_dir)
    if not store.root.is_dir():
        raise ValueError(f"{store.root}: no such run folder")
    record = store.read_run(fix="is this a folder written by bench run?")
    return Run(root=store.root, results=load_results(store.results_path), record=record)


def _as_run(run: Run | str | Path) -> Run:
    return run if isinstance(run, Run) else load_run(run)


# ---------------------------------------------------------------- meshes as given


@dataclass(frozen=True)
class _MeshInput:
    """A mesh as the user gave it and the cleaned `Mesh` the suite works on."""

    mesh: Mesh
    vertex_map: np.ndarray  # (V_in,) the cleaned mesh's vertex of each given vertex, -1 if dropped
    given_ids: np.ndarray  # (V,) the given vertex id of each cleaned vertex (the lowest of merged ones)
    repairs: dict
    sample: Sample | None = None

    @property
    def n_given(self) -> int:
        return int(len(self.vertex_map))

    def to_mesh_ids(self, ids, what: str) -> np.ndarray:
        """(K,) given vertex ids -> ids of the cleaned mesh; ValueError for one out of range or dropped."""
        ids = np.asarray(ids)
        if ids.ndim != 1 or (ids.size and not np.issubdtype(ids.dtype, np.integer)):
            raise ValueError(f"{what}: expected a 1-D array of integer vertex ids, got shape {ids.shape} "
                             f"of {ids.dtype}")
        ids = ids.astype(np.int64)
        bad = (ids < 0) | (ids >= self.n_given)
        if bad.any():
            raise ValueError(f"{what}: vertex id {int(ids[bad][0])} out of range [0, {self.n_given - 1}]")
        mapped = self.vertex_map[ids]
        if (mapped < 0).any():
            raise ValueError(f"{what}: vertex {int(ids[mapped < 0][0])} belongs to no face (dropped on load)")
        return mapped

    def to_mesh_values(self, values, what: str) -> np.ndarray:
        """(V_in,) per given vertex -> (V,) per cleaned vertex; ValueError on a wrong length or non-finite value."""
        values = np.asarray(values, dtype=np.float64)
        if values.shape != (self.n_given,):
            raise ValueError(f"{what}: expected shape ({self.n_given},), one value per vertex, got {values.shape}")
        out = values[self.given_ids]
        if not np.isfinite(out).all():
            raise ValueError(f"{what}: {int((~np.isfinite(out)).sum())} vertices have NaN or infinite values")
        return out

    def to_given_values(self, values: np.ndarray) -> np.ndarray:
        """(V,) per cleaned vertex -> (V_in,) per given vertex, NaN at a dropped one."""
        out = np.full(self.n_given, np.nan)
        kept = self.vertex_map >= 0
        out[kept] = values[self.vertex_map[kept]]
        return out


def _mesh_input(mesh) -> _MeshInput:
    from geometry.io import LoadedMesh, clean_arrays, file_vertex_ids, load_mesh_with_map
    from geometry.mesh import Mesh
    from shapes.sample import Sample

    sample = None
    if isinstance(mesh, Sample):
        sample, mesh = mesh, mesh.mesh
    if isinstance(mesh, Mesh):
        identity = np.arange(mesh.n_vertices, dtype=np.int64)
        return _MeshInput(mesh=mesh, vertex_map=identity, given_ids=identity, repairs={}, sample=sample)
    if isinstance(mesh, (str, Path)):
        loaded = load_mesh_with_map(mesh)
    elif hasattr(mesh, "vertices") and hasattr(mesh, "faces"):  # a trimesh.Trimesh, or anything shaped like one
        name = str(getattr(mesh, "metadata", {}).get("file_name") or "mesh")
        vertices, faces, vertex_map, repairs = clean_arrays(np.asarray(mesh.vertices), np.asarray(mesh.faces),
                                                            source=name)
        loaded = LoadedMesh(mesh=Mesh(vertices, faces, name=Path(name).stem), vertex_map=vertex_map, repairs=repairs)
    else:
        raise ValueError(f"mesh: expected a trimesh.Trimesh, a mesh file path, a geometry.mesh.Mesh or a "
                         f"shapes.sample.Sample, got {type(mesh).__name__}")
    return _MeshInput(mesh=loaded.mesh, vertex_map=np.asarray(loaded.vertex_map, dtype=np.int64),
                      given_ids=file_vertex_ids(loaded), repairs={k: int(v) for k, v in loaded.repairs.items() if v})


# ---------------------------------------------------------------- predict


class MethodLoadError(ValueError):
    """A method that cannot be made ready to predict (a learned one without a usable checkpoint)."""


def load_method(method: str, *, seed: int = 0, checkpoint: str | Path | None = None, device: str = "auto"):
    """A registered method ready to predict: a classical one as registered (with `seed`), a learned
    one from its checkpoint file.

    Raises:
        ValueError: an unknown method name.
        MethodLoadError: a learned method without a checkpoint, a checkpoint for a classical
            method, or a checkpoint that is missing or unreadable.
    """
    from methods.registry import UnknownMethodError, create_method, get_spec, method_class

    try:
        get_spec(method)
    except UnknownMethodError as exc:
        raise ValueError(str(exc)) from None
    if checkpoint is None:
        model = create_method(method, seed=seed)
        if model.needs_training:
            raise MethodLoadError(f"method {method!r} is learned: give its checkpoint file or the run folder "
                                  f"that trained it (runs store them under RUN_DIR/models/{method}/seed<k>/best.pt)")
        return model
    cls = method_class(method)
    if not hasattr(cls, "load"):
        raise MethodLoadError(f"method {method!r} takes no checkpoint")
    if not Path(checkpoint).is_file():
        raise MethodLoadError(f"checkpoint {checkpoint}: no such file")
    try:
        takes_device = "device" in cls.load.__code__.co_varnames
        return cls.load(checkpoint, device=device) if takes_device else cls.load(checkpoint)
    except Exception as exc:  # torch.load and load_state_dict fail in many ways on a bad file
        raise MethodLoadError(f"checkpoint {checkpoint}: not a readable {method} checkpoint "
                              f"({type(exc).__name__}: {str(exc).splitlines()[0][:200] if str(exc) else ''})") from None


@dataclass(frozen=True)
class Prediction:
    """A method's saliency on one mesh and the points the shared extraction takes from it.

    Attributes:
        method: the registered method name.
        saliency: (V_in,) float64, one value per vertex of the mesh as given (NaN at a vertex
            that belongs to no face and was dropped on load); larger = more likely a Schelling point.
        points: (P,) int64 vertex ids of the mesh as given, most salient first.
        top_percent, min_separation: the extraction (t in %, d times the normaliser) used.
        mesh: the (repaired) mesh the method ran on.
        mesh_points: (P,) the same points as vertex ids of `mesh`.
        mesh_saliency: (V_mesh,) the saliency on the vertices of `mesh`.
        repairs: {repair: count} applied on load, empty when none.
        geodesic: the geodesic backend of the extraction's distances.
        normalize: the distance normaliser ("sqrt_area" or "diameter").
    """

    method: str
    saliency: np.ndarray = field(repr=False)
    points: np.ndarray
    top_percent: float
    min_separation: float
    mesh: Mesh = field(repr=False)
    mesh_points: np.ndarray = field(repr=False)
    mesh_saliency: np.ndarray | None = field(default=None, repr=False)
    repairs: dict = field(default_factory=dict)
    geodesic: str = "heat"
    normalize: str = "sqrt_area"

    @property
    def xyz(self) -> np.ndarray:
        """(P, 3) positions of the points."""
        return self.mesh.vertices[self.mesh_points]


def predict(method: str, mesh, *, seed: int = 0, run: Run | str | Path | None = None,
            checkpoint: str | Path | None = None, top_percent: float | None = None,
            min_separation: float | None = None, device: str = "auto") -> Prediction:
    """Predict Schelling points on one mesh with a registered method, as `bench predict` does.

    Args:
        method: a registered name (`bench ls`), variants as ``name[key=value]``.
        mesh: a trimesh.Trimesh, a mesh file path, a geometry.mesh.Mesh or a Sample.
        seed: the method seed (random draws; which unit of `run`).
        run: a run folder (or `Run`) that holds the unit (method, seed): its tuned (t, d), its
            metric settings and, for a learned method, its stored checkpoint are used.
        checkpoint: a learned method's checkpoint file (default: the run's, when `run` is given).
        top_percent, min_separation: the extraction; default the run's tuned values, else
            `DEFAULT_TOP_PERCENT` and `DEFAULT_MIN_SEPARATION`.
        device: "auto", "cpu" or "cuda" for learned methods.
    Returns:
        A `Prediction` (saliency (V_in,), points (P,)).
    Raises:
        ValueError: an unknown method, a bad mesh, a run without that unit; `MethodLoadError`
            for a learned method without a usable checkpoint.
    """
    from bench.mesh_evaluator import EvalParams, MeshEvaluator
    from metrics.extraction import extract_points
    from shapes.sample import Sample

    given = _mesh_input(mesh)
    params, tuned = EvalParams(), (DEFAULT_TOP_PERCENT, DEFAULT_MIN_SEPARATION)
    if run is not None:
        run = _as_run(run)
        params, tuned = run.eval_params, run.extraction(method, seed)
        if checkpoint is None:
            checkpoint = run.checkpoint(method, seed)
    t = tuned[0] if top_percent is None else float(top_percent)
    d = tuned[1] if min_separation is None else float(min_separation)
    model = load_method(method, seed=seed, checkpoint=checkpoint, device=device)
    # As a run scores it: the map in its stored float32 form.
    saliency = np.asarray(model.predict(given.mesh), dtype=np.float32).astype(np.float64)
    evaluator = MeshEvaluator(Sample(mesh_id=given.mesh.name or "mesh", category="mesh", mesh=given.mesh,
                                     gt_points=np.zeros(0, dtype=np.int64)), params)
    points = extract_points(saliency=saliency, distance_from=evaluator.distance_from, top_percent=t,
                            min_separation=d)
    return Prediction(method=method, saliency=given.to_given_values(saliency), points=given.given_ids[points],
                      top_percent=t, min_separation=d, mesh=given.mesh, mesh_points=points, mesh_saliency=saliency,
                      repairs=given.repairs,
                      geodesic=evaluator.solver.backend_used, normalize=params.normalize)


# ---------------------------------------------------------------- score


@dataclass(frozen=True)
class Score:
    """Detection scores of one mesh under the protocol (the numbers results.csv holds per mesh).

    Attributes:
        f1, tpr, fdr: at the tolerance; fdr is 0 for an empty prediction.
        mde: mean normalised geodesic distance of the matched pairs; None without a match.
        n_pred, n_gt, tp: predicted points, GT points, matched pairs.
        points: (P,) the scored vertex ids of the mesh as given, most salient first.
        top_percent, min_separation: the extraction used; None for given points.
        tolerance: the matching tolerance (times the normaliser).
        metrics: {metric: value} of every per-mesh row results.csv holds for it (f1, tpr, fdr,
            mde, f1@r=..., the other protocols' rows).
    """

    f1: float
    tpr: float
    fdr: float
    mde: float | None
    n_pred: int
    n_gt: int
    tp: int
    points: np.ndarray
    top_percent: float | None
    min_separation: float | None
    tolerance: float
    metrics: dict = field(repr=False, default_factory=dict)


def score(mesh, gt_points=None, *, saliency=None, points=None, top_percent: float | None = None,
          min_separation: float | None = None, run: Run | str | Path | None = None) -> Score:
    """Score a saliency map or a point list against ground-truth points, the way a run scores a mesh.

    Args:
        mesh: a trimesh.Trimesh, a mesh file path, a geometry.mesh.Mesh, or a Sample (whose GT
            points, shipped heat map and votes are used).
        gt_points: (K,) GT vertex ids of the mesh as given (omit for a Sample).
        saliency: (V_in,) one value per vertex: extracted with (t, d), then scored.
        points: (P,) predicted vertex ids, most salient first: scored as given. Give exactly
            one of `saliency` and `points`.
        top_percent, min_separation: the extraction of `saliency` (default `DEFAULT_TOP_PERCENT`,
            `DEFAULT_MIN_SEPARATION`).
        run: a run folder (or `Run`) whose metric settings (tolerance, normaliser, geodesics)
            to use instead of the protocol defaults.
    Returns:
        A `Score`.
    Raises:
        ValueError: both or neither of saliency and points, wrong lengths, ids out of range.
    """
    from bench.mesh_evaluator import EvalParams, MeshEvaluator
    from shapes.sample import Sample

    if (saliency is None) == (points is None):
        raise ValueError("score: give exactly one of saliency= (one value per vertex) and points= (vertex ids)")
    given = _mesh_input(mesh)
    if given.sample is not None and gt_points is None:
        sample = given.sample
    elif gt_points is None:
        raise ValueError("score: gt_points is needed unless the mesh is a Sample with its ground truth")
    else:
        sample = Sample(mesh_id=given.mesh.name or "mesh", category="mesh", mesh=given.mesh,
                        gt_points=given.to_mesh_ids(gt_points, "gt_points"))
    params = _as_run(run).eval_params if run is not None else EvalParams()
    evaluator = MeshEvaluator(sample, params)
    t: float | None
    d: float | None
    if saliency is not None:
        t = DEFAULT_TOP_PERCENT if top_percent is None else float(top_percent)
        d = DEFAULT_MIN_SEPARATION if min_separation is None else float(min_separation)
        result = evaluator.score(given.to_mesh_values(saliency, "saliency"), top_percent=t, min_separation=d)
    else:
        t = d = None
        result = evaluator.score_points(given.to_mesh_ids(points, "points"))
    s = result.scores
    return Score(f1=s.f1, tpr=s.tpr, fdr=s.fdr, mde=s.mde, n_pred=s.n_pred, n_gt=s.n_gt, tp=s.tp,
                 points=given.given_ids[result.points], top_percent=t, min_separation=d,
                 tolerance=params.tolerance, metrics={k: float(v) for k, v in result.metric_rows()})


# ---------------------------------------------------------------- paired difference


def paired_difference(run: Run | str | Path, reference: str, method: str, *, metric: str = "f1"
                      ) -> PairedDifference:
    """Reference minus method on a per-mesh metric of a run's clean test rows, paired by mesh, with
    the run's 95% bootstrap CI: the computation of the report's paired-differences table.

    Each method's per-mesh values are averaged over its seeds, the two (N,) vectors are paired
    over the meshes both have, and the mean of the (N,) differences is bootstrapped over meshes.

    Args:
        run: a run folder or `Run`.
        reference, method: two methods of the run.
        metric: a per-mesh metric of results.csv ("f1", "tpr", "fdr", "mde", ...).
    Returns:
        `metrics.paired.PairedDifference`: mean_diff, ci_low, ci_high, excludes_zero,
        n_meshes, seeds of each and the per-seed differences.
    Raises:
        ValueError: a method without clean test rows of `metric`, or no mesh in common.
    """
    from metrics.paired import paired_difference as paired_rows
    from metrics.rows import clean_test_rows

    run = _as_run(run)
    rows = clean_test_rows(run.results, metric=metric)
    for name in (reference, method):
        if not (rows["method"] == name).any():
            raise ValueError(f"{run.root}: no clean test rows of {metric!r} for {name!r} "
                             f"(methods: {', '.join(run.methods) or 'none'})")
    params = run.eval_params
    pair = paired_rows(rows[rows["method"] == reference], rows[rows["method"] == method], reference=reference,
                       method=method, n_resamples=params.bootstrap_resamples, seed=params.bootstrap_seed)
    if pair is None:
        raise ValueError(f"{run.root}: {reference} and {method} share no test mesh")
    return pair


__all__ = ["DEFAULT_MIN_SEPARATION", "DEFAULT_TOP_PERCENT", "MethodLoadError", "Prediction", "Run", "Score",
           "load_method", "load_run", "paired_difference", "predict", "score"]
