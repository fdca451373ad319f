"""Ground-truth heat maps built from points (docs/protocol.md section 2).

Default [suite choice]: T(v) = max_k exp(-d_g(v, g_k)^2 / (2 sigma^2)) with sigma =
0.03 * sqrt(area). The option ``style="chen"`` follows one public re-implementation of
Chen et al. 2012's maps: sigma = 0.01 * sqrt(area), a sum over points weighted by click
counts, cut off at 3 sigma, min-max normalised.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry.geodesic import GeodesicSolver
from geometry.mesh import Mesh


@dataclass(frozen=True)
class HeatmapParams:
    style: str = "max"  # "max" (suite default) or "chen"
    sigma_factor: float = 0.03  # sigma = sigma_factor * sqrt(area); "chen" uses 0.01


def heatmap_from_points(mesh: Mesh, points: np.ndarray, *, params: HeatmapParams = HeatmapParams(),
                        weights: np.ndarray | None = None, solver: GeodesicSolver | None = None) -> np.ndarray:
    """Heat map in [0, 1] from ground-truth vertex indices.

    Args:
        mesh: the mesh.
        points: (K,) int64 vertex indices.
        params: style and sigma factor.
        weights: (K,) click counts, "chen" style only (default all ones).
        solver: a prefactored solver for this mesh (built if None).
    Returns:
        (V,) float64 in [0, 1]; all zeros when there are no points.
    """
    points = np.asarray(points, dtype=np.int64).reshape(-1)
    if len(points) == 0:
        return np.zeros(mesh.n_vertices)
    solver = solver or GeodesicSolver(mesh)
    dist = solver.from_sources(points)  # (K, V)
    sigma = params.sigma_factor * np.sqrt(mesh.area)
    kernel = np.exp(-np.square(np.where(np.isfinite(dist), dist, 1e30)) / (2.0 * sigma ** 2))
    if params.style == "max":
        return kernel.max(axis=0)
    if params.style == "chen":
        w = np.ones(len(points)) if weights is None else np.asarray(weights, dtype=np.float64)
        kernel = np.where(dist <= 3.0 * sigma, kernel, 0.0)
        total = (w[:, None] * kernel).sum(axis=0)
        span = total.max() - total.min()
        return (total - total.min()) / span if span > 0 else np.zeros_like(total)
    raise ValueError(f"unknown heat-map style {params.style!r}; choose 'max' or 'chen'")
