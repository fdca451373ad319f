"""Geodesic distances on triangle meshes, prefactored once per mesh.

Backends (PROTOCOL section 4):
- ``heat``: the heat method (Crane et al. 2013) via potpourri3d, with its robust mode
  (intrinsic Delaunay refinement and mollification, Sharp and Crane 2020) on by default:
  the plain heat method is badly wrong on sliver triangles, the robust one is not
  (``tests/test_geodesic.py`` checks both against exact geodesics on a UV-capped capsule).
- ``exact``: the MMP exact polyhedral geodesics of libigl, per source; slow, for final tables.

The robust mode alone does not save the heat method on every mesh: on a UV-capped capsule
(long thin cylinder triangles) it still reports distances far below the straight-line
distance. So the heat backend is guarded: at construction it solves from a few probe
sources in every connected component and checks the hard lower bound geodesic >= Euclidean distance. On a violation
larger than ``GUARD_TOLERANCE`` of the largest distance it retries with longer diffusion
times (``RETRY_T_COEFS``; a longer time is smoother and more robust on poor triangles,
Crane et al. 2013, section 3.2.4), and if every one fails it switches the mesh to the exact
backend with a warning. ``backend_used`` and ``t_coef_used`` record what was used.

Vertices in another connected component than every source get ``inf``.

Exact geodesics can be *truncated* (``exact_radius=R``): every use in the protocol compares
distances with thresholds of at most 0.2 sqrt(area), and a shortest path of length < R from
a source never leaves the Euclidean ball of radius R around it. So the exact solve runs on
the faces within R + (longest edge) of the source only: distances below R are exact, those
beyond are >= R or inf. This makes the exact backend (and the heat fallback) affordable.
"""
from __future__ import annotations

from collections import OrderedDict
from typing import Iterable

import numpy as np

from geometry.mesh import Mesh
from geometry.topology import connected_components

BACKENDS = ("heat", "exact")
# Allowed shortfall below the Euclidean bound, relative to the largest distance. The heat
# method's ordinary error on real meshes reaches 1-7% of the largest distance (PROTOCOL
# section 4) and is mostly far from the source; the failure it guards against is larger
# (16% on the UV-capped capsule).
GUARD_TOLERANCE = 0.05
GUARD_PROBES = 3
RETRY_T_COEFS = (2.0, 4.0, 8.0)


class GeodesicFallbackWarning(UserWarning):
    """The heat method failed its lower-bound check on a mesh; exact geodesics are used instead."""


class GeodesicSolver:
    """Distances from vertex sources on one mesh, with a cache of single-source fields.

    Args:
        mesh: the mesh.
        backend: "heat" (default) or "exact".
        robust: heat backend only: use potpourri3d's robust (intrinsic Delaunay) operator.
        t_coef: heat backend only: diffusion time as a multiple of the mean edge length squared.
        cache_size: how many single-source distance fields to keep.
        guard: heat backend only: run the lower-bound check and fall back to exact on failure.
        exact_radius: truncate exact solves at this distance (see module docstring); None = full.
    """

    def __init__(self, mesh: Mesh, *, backend: str = "heat", robust: bool = True,
                 t_coef: float = 1.0, cache_size: int = 512, guard: bool = True,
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
        self._cache: OrderedDict[int, np.ndarray] = OrderedDict()
        self._cache_size = cache_size
        self._heat = None
        self.t_coef_used = None
        if backend == "heat":
            import potpourri3d as pp3d

            tries = (t_coef, *[t for t in RETRY_T_COEFS if t > t_coef]) if guard else (t_coef,)
            for t in tries:
                self._heat = pp3d.MeshHeatMethodDistanceSolver(
                    np.ascontiguousarray(mesh.vertices), np.ascontiguousarray(mesh.faces),
                    t_coef=t, use_robust=robust)
                if not guard or self._passes_lower_bound_check():
                    self.t_coef_used = t
                    break
            else:
                import warnings

                warnings.warn(f"{mesh.name or 'mesh'}: heat-method geodesics fall below the Euclidean "
                              f"lower bound; using exact geodesics for this mesh", GeodesicFallbackWarning,
                              stacklevel=2)
                self._heat = None
        self.backend_used = "heat" if self._heat is not None else "exact"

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
                dist = self._compute(probe)[members]
                euclid = np.linalg.norm(vertices[members] - vertices[probe], axis=1)
                scale = float(euclid.max()) or 1.0
                if float(np.max(euclid - dist)) > GUARD_TOLERANCE * scale:
                    return False
                probe = int(members[np.argmax(euclid)])
        return True

    @property
    def params(self) -> dict:
        """The backend settings, for provenance."""
        return {"backend": self.backend, "backend_used": self.backend_used, "robust": self.robust,
                "t_coef": self.t_coef, "t_coef_used": self.t_coef_used, "exact_radius": self.exact_radius}

    def _compute(self, source: int) -> np.ndarray:
        if self._heat is not None:
            dist = np.asarray(self._heat.compute_distance(int(source)), dtype=np.float64)
        else:
            dist = self._exact(source, self.exact_radius)
        dist = np.maximum(dist, 0.0)
        dist[int(source)] = 0.0
        dist[self._components != self._components[source]] = np.inf
        return dist

    def _exact(self, source: int, radius: float | None) -> np.ndarray:
        import igl

        vertices, faces = self.mesh.vertices, self.mesh.faces
        if radius is None:
            return np.asarray(igl.exact_geodesic(
                vertices, faces, np.array([source], dtype=np.int64), np.array([], dtype=np.int64),
                np.arange(len(vertices), dtype=np.int64), np.array([], dtype=np.int64)), dtype=np.float64)
        if self._tree is None:
            from scipy.spatial import cKDTree

            self._tree = cKDTree(vertices)
            edges = vertices[faces] - vertices[faces[:, [1, 2, 0]]]
            self._longest_edge = float(np.linalg.norm(edges, axis=2).max())
        near = np.zeros(len(vertices), dtype=bool)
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
        return dist

    def clear_cache(self) -> None:
        """Forget stored distance fields (the factorisation is kept)."""
        self._cache.clear()

    def from_source(self, source: int) -> np.ndarray:
        """(V,) distances from one vertex (cached, read-only)."""
        source = int(source)
        hit = self._cache.get(source)
        if hit is not None:
            self._cache.move_to_end(source)
            return hit
        dist = self._compute(source)
        dist.setflags(write=False)
        self._cache[source] = dist
        if len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return dist

    def from_sources(self, sources: Iterable[int]) -> np.ndarray:
        """(S, V) distance fields, one row per source."""
        sources = [int(s) for s in sources]
        if not sources:
            return np.zeros((0, self.mesh.n_vertices))
        return np.stack([self.from_source(s) for s in sources])

    def to_nearest(self, sources: Iterable[int]) -> np.ndarray:
        """(V,) distance to the nearest of several sources (min over per-source fields)."""
        fields = self.from_sources(sources)
        if len(fields) == 0:
            return np.full(self.mesh.n_vertices, np.inf)
        return fields.min(axis=0)

    def diameter(self) -> float:
        """Approximate geodesic diameter by a double sweep within the largest component
        (untruncated, whatever `exact_radius` is)."""
        labels, counts = np.unique(self._components, return_counts=True)
        start = int(np.nonzero(self._components == labels[np.argmax(counts)])[0][0])
        full = (lambda v: self._exact(v, None)) if self._heat is None else self.from_source
        far = full(start)
        a = int(np.argmax(np.where(np.isfinite(far), far, -1.0)))
        dist_a = full(a)
        return float(np.max(dist_a[np.isfinite(dist_a)]))
