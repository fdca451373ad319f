"""The shared extraction step: saliency -> Schelling points (docs/protocol.md section 3).

1. (face -> vertex saliency is the method's job, via `Mesh.faces_to_vertices`)
2. min-max normalise over the mesh;
3. candidates: the top t% most salient vertices (at least one);
4. greedy in descending saliency: accept a candidate only if its geodesic distance to every
   accepted point is at least d.
Ties in saliency are broken by vertex index, so extraction is deterministic.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

# (vertex, within) -> (V,) geodesic distances from the vertex, exact wherever they are below
# `within` (entries at or beyond it may be any value >= within, e.g. inf: a solver may stop there)
DistanceField = Callable[[int, float], np.ndarray]


def normalise_saliency(saliency: np.ndarray) -> np.ndarray:
    """(V,) -> (V,) min-max normalised to [0, 1]; a constant map becomes all zeros.

    Raises:
        ValueError: on a non-finite value (a method bug must not become a silent NaN).
    """
    saliency = np.asarray(saliency, dtype=np.float64)
    if not np.all(np.isfinite(saliency)):
        raise ValueError(f"saliency has {int((~np.isfinite(saliency)).sum())} non-finite values")
    low, high = float(saliency.min()), float(saliency.max())
    return (saliency - low) / (high - low) if high > low else np.zeros_like(saliency)


def candidate_order(saliency: np.ndarray, *, top_percent: float) -> np.ndarray:
    """Indices of the top `top_percent`% vertices, most salient first (ties: lower index first)."""
    n = len(saliency)
    count = min(n, max(1, math.ceil(top_percent / 100.0 * n)))
    order = np.lexsort((np.arange(n), -np.asarray(saliency, dtype=np.float64)))
    return order[:count]


def greedy_separated(candidates: np.ndarray, *, distance_from: DistanceField, min_separation: float,
                     n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """Greedy selection of candidates at least `min_separation` apart.

    Args:
        candidates: (C,) vertex ids in priority order.
        distance_from: (vertex, within) -> (V,) geodesic distances from it (`DistanceField`);
            called with within = d.
        min_separation: d, in the same units as the distances.
        n_vertices: V.
    Returns:
        accepted (P,) vertex ids in acceptance order, and accepted_rank (P,) the position of
        each in `candidates` (so the result for a shorter candidate prefix is a prefix of it).
    """
    nearest = np.full(n_vertices, np.inf)
    accepted, ranks = [], []
    for rank, vertex in enumerate(candidates):
        if nearest[vertex] >= min_separation:
            accepted.append(int(vertex))
            ranks.append(rank)
            nearest = np.minimum(nearest, distance_from(int(vertex), min_separation))
    return np.asarray(accepted, dtype=np.int64), np.asarray(ranks, dtype=np.int64)


def extract_points(*, saliency: np.ndarray, distance_from: DistanceField, top_percent: float,
                   min_separation: float) -> np.ndarray:
    """Saliency -> predicted Schelling points.

    Args:
        saliency: (V,) per-vertex saliency, any finite range.
        distance_from: (vertex, within) -> (V,) geodesic distances (`DistanceField`, e.g.
            `MeshEvaluator.distance_from`), in the units of `min_separation`.
        top_percent: t, percentage of vertices kept as candidates.
        min_separation: d, minimum geodesic distance between accepted points.
    Returns:
        (P,) int64 vertex ids, most salient first.
    """
    normalised = normalise_saliency(saliency)
    candidates = candidate_order(normalised, top_percent=top_percent)
    points, _ = greedy_separated(candidates, distance_from=distance_from, min_separation=min_separation,
                                 n_vertices=len(normalised))
    return points


def extract_for_grid(*, saliency: np.ndarray, distance_from: DistanceField, top_percents: Sequence[float],
                     min_separations: Sequence[float]) -> dict[tuple[float, float], np.ndarray]:
    """`extract_points` for every (t, d) of a grid in one greedy pass per d.

    For a fixed d the greedy result of a shorter candidate list is a prefix of the result of
    a longer one, so each d needs only the pass over the largest t.

    Returns:
        {(t, d): (P,) int64 points} with d as given (same units as the distances).
    """
    normalised = normalise_saliency(saliency)
    order = candidate_order(normalised, top_percent=max(top_percents))
    n = len(normalised)
    out = {}
    for d in min_separations:
        points, ranks = greedy_separated(order, distance_from=distance_from, min_separation=d, n_vertices=n)
        for t in top_percents:
            count = min(n, max(1, math.ceil(t / 100.0 * n)))
            out[(t, d)] = points[ranks < count]
    return out
