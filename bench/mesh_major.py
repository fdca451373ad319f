"""Mesh-major evaluation: each mesh's geodesic solver and GT fields are built once per run
and shared by every unit (method x seed) and every cell of the (t, d) grid.

A task is one mesh and the list of units to evaluate on it. The worker loads the mesh (a task
carries its `shapes.sample_record.SampleRecord`, or a Sample held in memory), builds its
`MeshEvaluator`, reads each unit's stored saliency map from the run folder, evaluates them
all, and drops mesh and evaluator before its next mesh: a worker holds one mesh and its solver
at a time (the memory bound is one evaluator, measured in `bench profile` and
docs/geodesics.md), and neither meshes nor maps travel through the pool.

Training-time validation (learned methods select their checkpoint on tuning-split F1)
happens before the maps exist, inside the training process, through the views of
`bench.validation_views`, kept for every round.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from bench.executors import parallel_map
from bench.mesh_evaluator import EvalParams, MeshEvaluator, MeshResult
from bench.store import RunStore
from shapes.sample import Sample
from shapes.sample_record import SampleLike


@dataclass(frozen=True)
class UnitRef:
    """A unit whose stored maps a mesh task evaluates; (t, d) only when scoring."""

    method: str
    seed: int
    top_percent: float | None = None
    min_separation: float | None = None
    top_percents: tuple | None = None  # the unit's own grid axes when tuning (None: the run's)
    separations: tuple | None = None


def _load_map(store: RunStore, unit: UnitRef, sample: Sample):
    saliency = store.load_saliency(unit.method, unit.seed, sample.mesh_id, sample.n_vertices)
    if saliency is None:
        raise FileNotFoundError(f"{store.saliency_path(unit.method, unit.seed, sample.mesh_id)}: saliency map "
                                f"missing or damaged before evaluation")
    return saliency


def _grid_task(args) -> list[dict]:
    item, params, root, units = args
    sample = item.load()
    store, evaluator = RunStore(root), MeshEvaluator(sample, params)
    return [evaluator.grid_f1(_load_map(store, u, sample), top_percents=u.top_percents, separations=u.separations)
            for u in units]


def _score_task(args) -> list[MeshResult]:
    item, params, root, units, clean_points = args
    sample = item.load()
    store, evaluator = RunStore(root), MeshEvaluator(sample, params)
    return [evaluator.score(_load_map(store, u, sample), top_percent=u.top_percent, min_separation=u.min_separation,
                            clean_points=None if clean_points is None else clean_points[i])
            for i, u in enumerate(units)]


def grids_per_unit(samples: Sequence[SampleLike], units: list[UnitRef], params: EvalParams, root: Path, *,
                   jobs: int) -> list[list[dict]]:
    """For each unit, the (t, d) -> F1 grid of every sample (unit-major lists of mesh grids)."""
    per_mesh = parallel_map(_grid_task, [(s, params, root, units) for s in samples], jobs=jobs,
                            desc=f"tune t,d on {len(samples)} meshes x {len(units)} units")
    return [[mesh[i] for mesh in per_mesh] for i in range(len(units))]


def scores_per_unit(samples: Sequence[SampleLike], units: list[UnitRef], params: EvalParams, root: Path, *,
                    jobs: int, clean_points: list[list] | None = None) -> list[list[MeshResult]]:
    """For each unit (with its frozen t, d), the MeshResult of every sample.

    `clean_points[m][u]`: unit u's clean detections carried onto perturbed sample m (-1:
    removed), for the repeatability rows; None on clean meshes."""
    tasks = [(s, params, root, units, None if clean_points is None else clean_points[m])
             for m, s in enumerate(samples)]
    per_mesh = parallel_map(_score_task, tasks, jobs=jobs,
                            desc=f"score {len(samples)} test meshes x {len(units)} units")
    return [[mesh[i] for mesh in per_mesh] for i in range(len(units))]
