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
sources and checks the hard lower bound geodesic >= Euclidean distance; a violation larger
than ``GUARD_TOLERANCE`` of the largest distance switches this mesh to the exact backend,
with a warning, and ``backend_used`` records it.

Vertices in another connected component than every source get ``inf``.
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
    """

    def __init__(self, mesh: Mesh, *, backend: str = "heat", robust: bool = True,
                 t_coef: float = 1.0, cache_size: int = 512, guard: bool = True) -> None:
        if backend not in BACKENDS:
            raise ValueError(f"unknown geodesic backend {backend!r}; choose from {BACKENDS}")
        self.mesh = mesh
        self.backend = backend
        self.robust = robust
        self.t_coef = t_coef
        self._components = connected_components(mesh.faces, mesh.n_vertices)
        self._cache: OrderedDict[int, np.ndarray] = OrderedDict()
        self._cache_size = cache_size
        self._heat = None
        if backend == "heat":
            import potpourri3d as pp3d

            self._heat = pp3d.MeshHeatMethodDistanceSolver(
                np.ascontiguousarray(mesh.vertices), np.ascontiguousarray(mesh.faces),
                t_coef=t_coef, use_robust=robust)
            if guard and not self._passes_lower_bound_check():
                import warnings

                warnings.warn(f"{mesh.name or 'mesh'}: heat-method geodesics fall below the Euclidean "
                              f"lower bound; using exact geodesics for this mesh", GeodesicFallbackWarning,
                              stacklevel=2)
                self._heat = None
                self._cache.clear()
        self.backend_used = "heat" if self._heat is not None else "exact"

    def _passes_lower_bound_check(self) -> bool:
        vertices = self.mesh.vertices
        probe = int(np.argmin(vertices[:, 0]))
        for _ in range(GUARD_PROBES):
            dist = self._compute(probe)
            euclid = np.linalg.norm(vertices - vertices[probe], axis=1)
            finite = np.isfinite(dist)
            scale = float(euclid[finite].max()) or 1.0
            if float(np.max(euclid[finite] - dist[finite])) > GUARD_TOLERANCE * scale:
                return False
            probe = int(np.argmax(np.where(finite, euclid, -1.0)))
        return True

    @property
    def params(self) -> dict:
        """The backend settings, for provenance."""
        return {"backend": self.backend, "backend_used": self.backend_used, "robust": self.robust,
                "t_coef": self.t_coef}

    def _compute(self, source: int) -> np.ndarray:
        if self._heat is not None:
            dist = np.asarray(self._heat.compute_distance(int(source)), dtype=np.float64)
        else:
            import igl

            targets = np.arange(self.mesh.n_vertices, dtype=np.int64)
            dist = np.asarray(igl.exact_geodesic(
                self.mesh.vertices, self.mesh.faces, np.array([source], dtype=np.int64),
                np.array([], dtype=np.int64), targets, np.array([], dtype=np.int64)), dtype=np.float64)
        dist = np.maximum(dist, 0.0)
        dist[int(source)] = 0.0
        dist[self._components != self._components[source]] = np.inf
        return dist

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
        """Approximate geodesic diameter by a double sweep within the largest component."""
        labels, counts = np.unique(self._components, return_counts=True)
        start = int(np.nonzero(self._components == labels[np.argmax(counts)])[0][0])
        far = self.from_source(start)
        a = int(np.argmax(np.where(np.isfinite(far), far, -1.0)))
        dist_a = self.from_source(a)
        return float(np.max(dist_a[np.isfinite(dist_a)]))
