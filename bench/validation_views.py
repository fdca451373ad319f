"""Training-time validation: what a tuning mesh's tuned F1 needs, built once and kept.

A learned unit selects its checkpoint on the tuned F1 of its tuning-split maps
(`bench.runner.TunedF1Score`), scored after every round (docs/protocol.md section 5). The
weights change the map; nothing else does. So each tuning mesh gets one `ValidationView`
per process, kept for every round and every unit the process trains:

- the normalisation scale and the GT distance fields (G, V), which score predicted points;
- the distance field of every vertex the greedy extraction has accepted before, kept only
  below the largest separation of the grid, as (index, distance) pairs. That is all the greedy
  ever compares (a pair beyond it is at least the separation whichever value it holds), and
  it costs about a tenth of a dense field. Once `KEPT_FIELD_BYTES` are held, each mesh drops
  after its round the fields that round did not read;
- the geodesic solver (its factorisation), resident for the meshes that fit in the process's
  budget (`resident_budget`: `RESIDENT_SOLVER_BYTES`, or less where a quarter of the machine's
  memory split between the trainings that run at once is less). The solver of any other mesh
  is rebuilt only in a round that needs a field that is not kept, and dropped after that mesh.
  The mesh itself is held only by a resident solver: a view of a sample record
  (`shapes.sample_record`) loads the mesh again to rebuild its solver.

Both stores admit first come, first kept; they never evict the least recently used. Validation
visits the same meshes in the same order every round, and on such a cycle LRU misses on every
access once the split outgrows the budget. (That is what the per-round evaluator cache this
replaced did on 57 real-size meshes: every round rebuilt every factorisation and every field.)

The numbers are those of `MeshEvaluator.grid_f1`, bit for bit (tests/test_validation_views.py).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bench.mesh_evaluator import EvalParams, MeshEvaluator, grid_f1
from geometry.geodesic import GeodesicSolver
from shapes.sample_record import SampleLike

# [suite choice] memory per training process for resident geodesic solvers, counted as
# FACTOR_BYTES_PER_VERTEX per vertex (the heat factorisation, measured: 2.8 KiB per vertex at
# 17k vertices, 3.3 KiB at 28k, resident memory before and after building three solvers) plus
# a Steiner graph where the mesh fell back to one. 2.5 GiB holds all 58 tuning meshes of the
# real-size collection of docs/validation.md (658k vertices, about 2.2 GiB); at 1.5 GiB, 15 of
# them rebuilt their solver in every round (0.1-0.3 s each). A larger split rebuilds the rest.
RESIDENT_SOLVER_BYTES = 2560 * 2 ** 20
# [suite choice] the resident solvers of all the trainings that run at once take at most this
# share of the machine's memory: a process's budget is the smaller of RESIDENT_SOLVER_BYTES and
# its part of the share (2 trainings on 24 GiB: 3 GiB each, so 2.5 GiB; 16 on 64 GiB: 1 GiB)
RESIDENT_MEMORY_SHARE = 0.25
FACTOR_BYTES_PER_VERTEX = 3500
# the batched heat solver's factors and halfedge operators (geometry.heat_geodesic), measured the
# same way in a fresh process: 2.74 KiB per vertex at 10k vertices, 2.24 at 17k, 2.23 at 28k
# (potpourri3d's: 3.36, 3.24, 3.62)
BATCHED_FACTOR_BYTES_PER_VERTEX = 2900
# [suite choice] memory per training process for kept truncated distance fields. Past it, a
# mesh drops after its round the fields that round did not read (points no longer accepted).
KEPT_FIELD_BYTES = 768 * 2 ** 20


def physical_memory_bytes() -> int | None:
    """The machine's physical memory, or None where the platform does not say."""
    import os

    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        return None


def resident_budget(processes: int, memory_bytes: int | None = None) -> int:
    """Bytes of resident solvers for one of `processes` trainings running at once
    (`RESIDENT_MEMORY_SHARE` of `memory_bytes`, the machine's by default, split between them,
    at most `RESIDENT_SOLVER_BYTES`)."""
    memory = physical_memory_bytes() if memory_bytes is None else memory_bytes
    if memory is None:
        return RESIDENT_SOLVER_BYTES
    return min(RESIDENT_SOLVER_BYTES, int(RESIDENT_MEMORY_SHARE * memory / max(1, int(processes))))


def solver_bytes(solver: GeodesicSolver) -> int:
    """Approximate memory of a solver without its field cache: factorisation and Steiner graph."""
    per_vertex = BATCHED_FACTOR_BYTES_PER_VERTEX if solver.heat_solver == "batched" else FACTOR_BYTES_PER_VERTEX
    return per_vertex * solver.mesh.n_vertices + solver.nbytes


@dataclass
class ViewCounts:
    """What the views of one process have done: fields read from the store or solved, and
    solvers built (the first build of each view included)."""

    fields_kept: int = 0
    fields_solved: int = 0
    solvers_built: int = 0

    def as_dict(self) -> dict:
        return {"fields_kept": self.fields_kept, "fields_solved": self.fields_solved,
                "solvers_built": self.solvers_built}


def counts_since(before: dict, now: dict) -> dict:
    """What the views did between two `view_counts()`, with the kept-field memory now."""
    return {**{k: now[k] - before[k] for k in ViewCounts().as_dict()}, "kept_field_bytes": now["kept_field_bytes"]}


@dataclass
class _Budget:
    resident_bytes: int = RESIDENT_SOLVER_BYTES
    field_bytes: int = KEPT_FIELD_BYTES
    resident_used: int = 0
    field_used: int = 0
    counts: ViewCounts = field(default_factory=ViewCounts)


class ValidationView:
    """One tuning mesh's weight-independent state for `grid_f1` (see the module docstring).

    Args:
        sample: the tuning mesh and its GT points (a record, or a Sample held in memory).
        params: the run's metric parameters (grid, tolerance, normaliser, geodesic backend).
        budget: the process's memory budgets and counters (shared by its views).
    """

    def __init__(self, sample: SampleLike, params: EvalParams, budget: _Budget) -> None:
        evaluator = MeshEvaluator(sample.load(), params, field_cache_bytes=0)
        budget.counts.solvers_built += 1
        self.source, self.params, self._budget = sample, params, budget
        self.n_vertices = sample.n_vertices
        self.scale = evaluator.scale
        self.gt_fields = evaluator.gt_fields  # (G, V) normalised
        self.radius = float(max(params.separations))  # normalised; the fields are kept below it
        self._backend = evaluator.solver.backend_used
        self._exact_radius = evaluator.solver.exact_radius
        self._fields: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # vertex -> ((K,) int32 ids, (K,) distances)
        self._read: set[int] = set()  # the vertices whose fields the current round asked for
        self._solver: GeodesicSolver | None = evaluator.solver
        cost = solver_bytes(evaluator.solver)
        self.resident = budget.resident_used + cost <= budget.resident_bytes
        if self.resident:
            budget.resident_used += cost

    @property
    def nbytes(self) -> int:
        """Memory of the GT fields and the kept fields (the solver is counted apart)."""
        return int(self.gt_fields.nbytes + sum(i.nbytes + d.nbytes for i, d in self._fields.values()))

    def _solver_now(self) -> GeodesicSolver:
        if self._solver is None:
            # the backend the first build's guard chose, so no guard again
            self._solver = GeodesicSolver(self.source.load().mesh, backend=self._backend, guard=False, cache_bytes=0,
                                          exact_radius=self._exact_radius)
            self._budget.counts.solvers_built += 1
        return self._solver

    def distance_from(self, vertex: int, within: float | None = None) -> np.ndarray:
        """(V,) normalised distances from a vertex, exact below `within` (<= the grid's largest
        separation) and >= `within` or inf beyond: `MeshEvaluator.distance_from`'s contract."""
        vertex = int(vertex)
        self._read.add(vertex)
        kept = self._fields.get(vertex)
        n = self.n_vertices
        if kept is not None:
            self._budget.counts.fields_kept += 1
            dense = np.full(n, np.inf)
            dense[kept[0]] = kept[1]
            return dense
        wide = self.radius if within is None else max(float(within), self.radius)
        dense = self._solver_now().from_source(vertex, wide * self.scale) / self.scale
        self._budget.counts.fields_solved += 1
        if within is None or within <= self.radius:
            near = np.flatnonzero(dense < self.radius).astype(np.int32)
            values = dense[near]
            cost = near.nbytes + values.nbytes
            if self._budget.field_used + cost <= self._budget.field_bytes:
                self._fields[vertex] = (near, values)
                self._budget.field_used += cost
        return dense

    def pred_gt_distances(self, points: np.ndarray) -> np.ndarray:
        """(P, G) normalised distances between predicted and GT points."""
        return self.gt_fields[:, np.asarray(points, dtype=np.int64)].T

    def grid_f1(self, saliency: np.ndarray) -> dict[tuple[float, float], float]:
        """{(t, d): F1} over the run's grid; a non-resident solver is dropped afterwards, and so
        are the fields this round did not read once the field budget is full."""
        self._read = set()
        try:
            return grid_f1(saliency, distance_from=self.distance_from, pred_gt_distances=self.pred_gt_distances,
                           params=self.params)
        finally:
            if not self.resident:
                self._solver = None
            if self._budget.field_used >= self._budget.field_bytes:
                for vertex in [v for v in self._fields if v not in self._read]:
                    ids, values = self._fields.pop(vertex)
                    self._budget.field_used -= ids.nbytes + values.nbytes


_VIEWS: dict = {}
_BUDGET = _Budget()


def validation_view(sample: SampleLike, params: EvalParams) -> ValidationView:
    """The process's view of a tuning mesh (a record or a sample), built on first use."""
    key = (sample.mesh_id, sample.content_hash, tuple(sample.gt_points.tolist()), params)
    view = _VIEWS.get(key)
    if view is None:
        view = _VIEWS[key] = ValidationView(sample, params, _BUDGET)
    return view


def view_counts() -> dict:
    """The process's counters so far (`ViewCounts.as_dict`) and the memory of its kept fields."""
    return {**_BUDGET.counts.as_dict(), "kept_field_bytes": _BUDGET.field_used}


def set_resident_budget(resident_bytes: int) -> None:
    """The budget of solvers admitted from now on (views kept so far keep theirs)."""
    _BUDGET.resident_bytes = int(resident_bytes)


def reset_views(*, resident_bytes: int = RESIDENT_SOLVER_BYTES, field_bytes: int = KEPT_FIELD_BYTES) -> None:
    """Forget every view and set the budgets (tests and benchmarks)."""
    global _BUDGET
    _VIEWS.clear()
    _BUDGET = _Budget(resident_bytes=resident_bytes, field_bytes=field_bytes)
