"""Smoothing of per-vertex scalar fields."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from geometry.mesh import Mesh


def vertex_adjacency(mesh: Mesh) -> sp.csr_matrix:
    """(V, V) symmetric 0/1 edge adjacency."""
    f = mesh.faces
    rows = np.concatenate([f[:, 0], f[:, 1], f[:, 2], f[:, 1], f[:, 2], f[:, 0]])
    cols = np.concatenate([f[:, 1], f[:, 2], f[:, 0], f[:, 0], f[:, 1], f[:, 2]])
    adj = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(mesh.n_vertices,) * 2)
    adj.data[:] = 1.0
    return adj


def uniform_laplacian_smooth(mesh: Mesh, values: np.ndarray, *, steps: int = 1) -> np.ndarray:
    """Repeated averaging of each vertex with its one-ring neighbours (itself included).

    Args:
        mesh: the mesh.
        values: (V,) field.
        steps: number of averaging steps (0 returns a copy).
    Returns:
        (V,) smoothed field.
    """
    out = np.asarray(values, dtype=np.float64).copy()
    if steps <= 0:
        return out
    adj = vertex_adjacency(mesh) + sp.identity(mesh.n_vertices, format="csr")
    degree = np.asarray(adj.sum(axis=1)).reshape(-1)
    for _ in range(steps):
        out = (adj @ out) / degree
    return out
