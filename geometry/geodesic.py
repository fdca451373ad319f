"""Geodesic distances on triangle meshes, prefactored once per mesh.

Backends (docs/protocol.md section 4):
- ``heat``: the heat method (Crane et al. 2013) with the robust operators (intrinsic Delaunay
  triangulation and mollification, Sharp and Crane 2020) on by default: the plain heat method
  is badly wrong on sliver triangles, the robust one less so. Solved for a block of sources
  at once by `geometry.heat_geodesic` on edge-manifold, oriented meshes, one source at a time
  by potpourri3d (whose tufted cover takes any mesh) on the others. A mesh of more than
  HEAT_MAX_VERTICES vertices starts on the Steiner graph instead, before any factorisation.
- ``steiner``: shortest paths through Steiner points on the edges
  (`geometry.steiner_geodesic`, Lanthier et al. 1997): upper bounds of the exact distances
  whose error depends on the point spacing, not on the shape of the triangles.
- ``exact``: the MMP exact polyhedral geodesics of libigl, per source; slow, for checks.

The robust mode does not save the heat method on every mesh: on a UV-capped capsule (a band
of 20:1 cylinder triangles) it reports distances up to 0.26 sqrt(area) below the exact ones,
far below the straight-line distance. So the heat backend is guarded: at construction it
solves from a few probe sources in every connected component and checks the hard lower
bound geodesic >= Euclidean distance. On a violation larger than ``GUARD_TOLERANCE`` of the
component's extent the mesh switches to the Steiner backend, with a warning;
``backend_used`` records it. Chosen by measurement against exact geodesics
(``tests/benchmarks/test_geodesic_fallback.py``, docs/geodesics.md): longer diffusion times
(t_coef 2, 4, 8, the former retries) do not pass the capsule (still 0.16 below at 8) and
make well-shaped meshes worse (fandisk: max error 0.024 -> 0.055 sqrt(area)); the Steiner
graph at 3 points per median edge has a max error of 0.012 (capsule; 0.005 within 0.25
sqrt(area) of the source), 0.010 (fandisk) and 0.022 (an anisotropically decimated CAD box)
sqrt(area), is never below the exact distance, and costs a few milliseconds per truncated source.

Vertices in another connected component than every source get ``inf``.

Exact and Steiner geodesics can be *truncated* (``exact_radius=R``): every use in the protocol
compares distances with thresholds of at most 0.2 sqrt(area), so distances beyond R need not
be known. Exact solves then run on the faces within R + (longest edge) of the source only
(a shortest path of length < R never leaves the Euclidean ball of radius R), Steiner solves
stop Dijkstra at R: distances below R are as without truncation, those beyond are >= R or inf.
"""
from __future__ import annotations

from collections import OrderedDict
from collections.abc import Iterable

import numpy as np

from geometry.heat_geodesic import BatchedHeatSolver, supports_mesh
from geometry.mesh import Mesh
from geometry.steiner_geodesic import SteinerGraph, median_edge_length
from geometry.topology import connected_components

BACKENDS = ("heat", "steiner", "exact")
# Allowed shortfall below the Euclidean bound, relative to the largest distance. The heat
# method's ordinary error on real meshes reaches 1-7% of the largest distance (docs/protocol.md
# section 4) and is mostly far from the source; the failure it guards against is larger
# (16% on the UV-capped capsule).
GUARD_TOLERANCE = 0.05
GUARD_PROBES = 3
# [suite choice] above this many vertices the heat backend starts on the Steiner graph, before any
# factorisation: the two Cholesky factors grow faster than the mesh (measured in docs/geodesics.md:
# 14 s for 164k vertices, over 60 s and 2 GB for 655k), while every use in the protocol reads
# distances below 0.2 sqrt(area), which truncated Dijkstra reaches locally
HEAT_MAX_VERTICES = 250_000
# [suite choice] Steiner points: an edge as long as the median edge gets 2 interior points
# (spacing = median edge / 3); measured against exact geodesics in docs/geodesics.md.
STEINER_POINTS_PER_MEDIAN_EDGE = 3
# [suite choice] memory for cached distance fields per solver (the GT fields and the
# separation checks of the (t, d) grid reuse them); about 1,100 fields at 28k vertices
FIELD_CACHE_BYTES = 256 * 2 ** 20


class OneSourceHeatSolver:
    """potpourri3d's robust heat method (tufted cover, so any mesh), one source per solve:
    for the meshes `heat_geodesic.supports_mesh` refuses (non-manifold or inconsistently
    oriented)."""

    name = "potpourri3d"

    def __init__(self, mesh: Mesh, *, t_coef: float, robust: bool) -> None:
        import potpourri3d as pp3d

        self._solver = pp3d.MeshHeatMethodDistanceSolver(
            np.ascontiguousarray(mesh.vertices), np.ascontiguousarray(mesh.faces), t_coef=t_coef, use_robust=robust)
        self.t_coef_used = t_coef

    def distances(self, sources: np.ndarray) -> np.ndarray:
        """(S, V) distances, one solve per source."""
        return np.stack([np.asarray(self._solver.compute_distance(int(s)), dtype=np.float64) for s in sources])


def heat_solver(mesh: Mesh, *, t_coef: float, robust: bool) -> BatchedHeatSolver | OneSourceHeatSolver:
    """The batched solver where the mesh allows it (edge-manifold, oriented), else potpourri3d's."""
    if supports_mesh(mesh.faces):
        return BatchedHeatSolver(mesh.vertices, mesh.faces, t_coef=t_coef, robust=robust)
    return OneSourceHeatSolver(mesh, t_coef=t_coef, robust=robust)


class GeodesicFallbackWarning(UserWarning):
    """The heat method failed its lower-bound check on a mesh, or the mesh is larger than
    HEAT_MAX_VERTICES; Steiner-graph geodesics are used instead."""


def _unreached_as_inf(dist: np.ndarray, source: int) -> np.ndarray:
    """libigl's exact geodesics report 0, not inf, at vertices the propagation did not reach
    (on a truncated patch of an anisotropic CAD mesh: 2 vertices 0.4 sqrt(area) away); the
    mesh has no duplicate vertices, so 0 anywhere but at the source means unreached."""
    dist = np.where(dist > 0, dist, np.inf)
    dist[int(source)] = 0.0
    return dist


class GeodesicSolver:
    """Distances from vertex sources on one mesh, with a cache of single-source fields.

    Args:
        mesh: the mesh.
        backend: one of BACKENDS ("heat" by default).
        robust: heat backend only: use potpourri3d's robust (intrinsic Delaunay) operator.
        t_coef: heat backend only: diffusion time as a multiple of the mean edge length squared.
        cache_bytes: memory for stored single-source distance fields (least recently used go;
            at least 8 fields are kept).
        guard: heat backend only: run the lower-bound check and switch to Steiner on failure.
        exact_radius: truncate exact and Steiner solves at this distance (see module
            docstring); None = full.
    """

    def __init__(self, mesh: Mesh, *, backend: str = "heat", robust: bool = True,
                 t_coef: float = 1.0, cache_bytes: int = FIELD_CACHE_BYTES, guard: bool = True,
                 exact_radius: float | None = None) -> None:
        if backend not in BACKENDS:
            raise ValueError(f"unknown geodesic backend {backend!r}; choose from {BACKENDS}")
        self.mesh = mesh
        self.backend = backend
        self.robust = robust
        self.t_coef = t_coef
        self.exact_radius = exact_radius
        self._tree = None
        self._components = connected_components(mesh.faces, mesh.n_vertices)
        self._cache: OrderedDict[int, tuple[np.ndarray, float]] = OrderedDict()  # source -> (field, radius)
        self._cache_size = max(8, int(cache_bytes) // (8 * max(mesh.n_vertices, 1)))
        self._heat: BatchedHeatSolver | OneSourceHeatSolver | None = None
        self._steiner = None
        self.t_coef_used = None
        self.heat_solver = None
        self.backend_used = backend
        self.fallback = None
        if backend == "heat" and mesh.n_vertices > HEAT_MAX_VERTICES:
            import warnings

            warnings.warn(f"{mesh.name or 'mesh'}: {mesh.n_vertices} vertices, more than the heat method's "
                          f"{HEAT_MAX_VERTICES}; using Steiner-graph geodesics for this mesh",
                          GeodesicFallbackWarning, stacklevel=2)
            self.backend_used, self.fallback = "steiner", "size"
        elif backend == "heat":
            self._heat = heat_solver(mesh, t_coef=t_coef, robust=robust)
            self.heat_solver = self._heat.name
            self.t_coef_used = self._heat.t_coef_used
            if guard and not self._passes_lower_bound_check():
                import warnings

                warnings.warn(f"{mesh.name or 'mesh'}: heat-method geodesics fall below the Euclidean "
                              f"lower bound; using Steiner-graph geodesics for this mesh",
                              GeodesicFallbackWarning, stacklevel=2)
                self._heat, self.t_coef_used, self.heat_solver, self.backend_used = None, None, None, "steiner"
                self.fallback = "guard"
        if self.backend_used == "steiner":
            spacing = median_edge_length(mesh.vertices, mesh.faces) / STEINER_POINTS_PER_MEDIAN_EDGE
            self._steiner = SteinerGraph(mesh.vertices, mesh.faces, spacing=spacing)

    def _passes_lower_bound_check(self) -> bool:
        """Geodesic >= Euclidean distance (within GUARD_TOLERANCE of the component's extent)
        from GUARD_PROBES probes in *every* connected component with a face: the min-x vertex,
        then the farthest vertex from the previous probe."""
        vertices = self.mesh.vertices
        on_faces = np.zeros(self.mesh.n_vertices, dtype=bool)
        on_faces[self.mesh.faces.ravel()] = True
        for label in np.unique(self._components[on_faces]):
            members = np.nonzero((self._components == label) & on_faces)[0]
            probe = int(members[np.argmin(vertices[members, 0])])
            for _ in range(GUARD_PROBES):
                dist = self._compute_many([probe], np.inf)[0][members]
                euclid = np.linalg.norm(vertices[members] - vertices[probe], axis=1)
                scale = float(euclid.max()) or 1.0
                if float(np.max(euclid - dist)) > GUARD_TOLERANCE * scale:
                    return False
                probe = int(members[np.argmax(euclid)])
        return True

    @property
    def params(self) -> dict:
        """The backend settings, for provenance."""
        return {"backend": self.backend, "backend_used": self.backend_used, "fallback": self.fallback,
                "heat_solver": self.heat_solver,
                "robust": self.robust, "t_coef": self.t_coef, "t_coef_used": self.t_coef_used,
                "exact_radius": self.exact_radius,
                "steiner_points_per_median_edge": STEINER_POINTS_PER_MEDIAN_EDGE}

    @property
    def nbytes(self) -> int:
        """Memory held by the cached fields and the Steiner graph (the heat factorisation,
        inside potpourri3d, is not counted)."""
        fields = sum(f.nbytes for f, _ in self._cache.values())
        return fields + (self._steiner.nbytes if self._steiner is not None else 0)

    def _compute_many(self, sources: list[int], radius: float) -> np.ndarray:
        """(S, V) fresh fields (not cached) truncated at `radius`, clamped at 0, inf outside
        each source's component."""
        if self._heat is not None:
            fields = self._heat.distances(np.asarray(sources, dtype=np.int64))
        elif self._steiner is not None:
            fields = self._steiner.distances(np.asarray(sources), limit=radius)
        else:
            fields = np.stack([self._exact(s, None if np.isinf(radius) else radius) for s in sources])
        fields = np.maximum(fields, 0.0)
        for row, source in zip(fields, sources, strict=True):
            row[int(source)] = 0.0
            row[self._components != self._components[source]] = np.inf
        return fields

    def _exact(self, source: int, radius: float | None) -> np.ndarray:
        import igl

        vertices, faces = self.mesh.vertices, self.mesh.faces
        if radius is None:
            return _unreached_as_inf(np.asarray(igl.exact_geodesic(
                vertices, faces, np.array([source], dtype=np.int64), np.array([], dtype=np.int64),
                np.arange(len(vertices), dtype=np.int64), np.array([], dtype=np.int64)), dtype=np.float64), source)
        if self._tree is None:
            from scipy.spatial import cKDTree

            self._tree = cKDTree(vertices)
            edges = vertices[faces] - vertices[faces[:, [1, 2, 0]]]
            self._longest_edge = float(np.linalg.norm(edges, axis=2).max())
        near = np.zeros(len(vertices), dtype=bool)
        assert self._tree is not None
        near[self._tree.query_ball_point(vertices[source], radius + self._longest_edge)] = True
        local_faces = faces[near[faces].all(axis=1)]
        used = np.unique(local_faces)
        local_index = np.full(len(vertices), -1, dtype=np.int64)
        local_index[used] = np.arange(len(used))
        local = np.asarray(igl.exact_geodesic(
            np.ascontiguousarray(vertices[used]), local_index[local_faces], np.array([local_index[source]]),
            np.array([], dtype=np.int64), np.arange(len(used), dtype=np.int64), np.array([], dtype=np.int64)),
            dtype=np.float64)
        dist = np.full(len(vertices), np.inf)
        dist[used] = local
        return _unreached_as_inf(dist, source)

    def clear_cache(self) -> None:
        """Forget stored distance fields (the factorisation is kept)."""
        self._cache.clear()

    def _radius(self, radius: float | None) -> float:
        """The truncation a request runs with: none for heat (its fields are global)."""
        if self._heat is not None:
            return np.inf
        if radius is None:
            return np.inf if self.exact_radius is None else float(self.exact_radius)
        return float(radius)

    def _cached(self, source: int, radius: float) -> np.ndarray | None:
        hit = self._cache.get(source)
        if hit is None or hit[1] < radius:
            return None
        self._cache.move_to_end(source)
        return hit[0]

    def _store(self, source: int, dist: np.ndarray, radius: float) -> None:
        dist.setflags(write=False)
        self._cache[source] = (dist, radius)
        self._cache.move_to_end(source)
        while len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)

    def _require_cached(self, source: int, radius: float) -> np.ndarray:
        hit = self._cached(source, radius)
        if hit is None:  # from_sources has just stored every source it needs
            raise RuntimeError(f"distance field of vertex {source} missing from the cache")
        return hit

    def from_source(self, source: int, radius: float | None = None) -> np.ndarray:
        """(V,) distances from one vertex (cached, read-only).

        Args:
            source: vertex id.
            radius: the distances are needed only below it: exact and Steiner solves stop
                there (entries beyond are >= radius or inf); None = the solver's
                `exact_radius`. The heat method always returns the whole field.
        """
        source, radius = int(source), self._radius(radius)
        hit = self._cached(source, radius)
        if hit is not None:
            return hit
        dist = self._compute_many([source], radius)[0]
        self._store(source, dist, radius)
        return dist

    def from_sources(self, sources: Iterable[int], radius: float | None = None) -> np.ndarray:
        """(S, V) distance fields, one row per source (the uncached ones solved in one batch)."""
        sources, radius = [int(s) for s in sources], self._radius(radius)
        if not sources:
            return np.zeros((0, self.mesh.n_vertices))
        missing = list(dict.fromkeys(s for s in sources if self._cached(s, radius) is None))
        fresh = dict(zip(missing, self._compute_many(missing, radius), strict=True)) if missing else {}
        for s, dist in fresh.items():
            self._store(s, dist, radius)
        return np.stack([fresh[s] if s in fresh else self._require_cached(s, radius) for s in sources])

    def to_nearest(self, sources: Iterable[int], radius: float | None = None) -> np.ndarray:
        """(V,) distance to the nearest of several sources (min over per-source fields)."""
        fields = self.from_sources(sources, radius)
        if len(fields) == 0:
            return np.full(self.mesh.n_vertices, np.inf)
        return fields.min(axis=0)

    def diameter(self) -> float:
        """Approximate geodesic diameter by a double sweep within the largest component
        (untruncated, whatever `exact_radius` is)."""
        labels, counts = np.unique(self._components, return_counts=True)
        start = int(np.nonzero(self._components == labels[np.argmax(counts)])[0][0])
        far = self.from_source(start, np.inf)
        a = int(np.argmax(np.where(np.isfinite(far), far, -1.0)))
        dist_a = self.from_source(a, np.inf)
        return float(np.max(dist_a[np.isfinite(dist_a)]))
