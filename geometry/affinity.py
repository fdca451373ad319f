"""kNN Gaussian affinity on face centroids: the Laplacian prior of SchellingFormer.

The paper's prior (docs/protocol.md section 6): L_ij = exp(-||p_i - p_j||^2 / sigma^2 + eps), L_ii = 1,
L~_ij = L_ij / (sum_{k != i} L_ik + delta) for j != i. The paper gives neither sigma,
eps nor delta. [suite choices, recorded in `AffinityParams`]: sigma = mean distance to the
k nearest neighbours over the point set; eps enters the denominator (sigma^2 + eps) to guard
a zero sigma (eps added inside the exponent is a constant factor that cancels in the row
normalisation, so the literal reading has no effect but through delta); delta = 1e-8.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class AffinityParams:
    k: int = 16
    sigma: float | None = None  # None: mean kNN distance
    eps: float = 1e-12
    delta: float = 1e-8


def knn(points: np.ndarray, k: int, queries: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """k nearest neighbours with a KD-tree (scipy cKDTree, all cores).

    Args:
        points: (N, 3) float.
        k: neighbours per query (clipped to N).
        queries: (M, 3) or None for points themselves (then column 0 is the point itself).
    Returns:
        distances (M, k) float64 ascending, indices (M, k) int64.
    """
    k = int(min(k, len(points)))
    tree = cKDTree(points)
    dist, idx = tree.query(points if queries is None else queries, k=k, workers=-1)
    if k == 1:
        dist, idx = dist[:, None], idx[:, None]
    return np.asarray(dist, np.float64), np.asarray(idx, np.int64)


def knn_gaussian_affinity(points: np.ndarray, params: AffinityParams = AffinityParams()
                          ) -> tuple[np.ndarray, np.ndarray, float]:
    """Row-normalised kNN Gaussian affinity L~ in neighbour-list form.

    Args:
        points: (N, 3) face centroids.
        params: k, sigma, eps, delta.
    Returns:
        neighbours (N, k) int64 with the point itself in column 0,
        weights (N, k) float64: 1 in column 0, L~_ij elsewhere,
        sigma actually used.
    """
    dist, idx = knn(points, params.k)
    off = dist[:, 1:]
    sigma = float(off.mean()) if params.sigma is None and off.size else float(params.sigma or 1.0)
    raw = np.exp(-(off ** 2) / (sigma ** 2 + params.eps))
    normalised = raw / (raw.sum(axis=1, keepdims=True) + params.delta)
    weights = np.concatenate([np.ones((len(points), 1)), normalised], axis=1)
    return idx, weights, sigma
