"""Mesh decimation and the transfer of per-vertex fields back to the full mesh.

`decimate` simplifies with fast-simplification (Sp4cerat's Fast-Quadric-Mesh-Simplification,
a quadric error metric edge collapser in the manner of Garland and Heckbert's QSlim, which
Song et al. 2014 use). The result is cleaned like a loaded file (`geometry.io.clean_arrays`:
merged duplicates, dropped degenerate faces and unreferenced vertices).

Transfers from a simplified mesh (V_s vertices) to N query points (usually the original
vertices):
- `nearest_vertex_map`: (N,) index of the nearest simplified vertex (KD-tree, Euclidean);
  a field f_s (V_s,) transfers as f_s[map];
- `barycentric_transfer`: (N, V_s) sparse matrix whose row n holds the barycentric
  coordinates of the closest point on the simplified surface to query n, so a field
  transfers as T @ f_s (linear, exact at the simplified vertices).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from geometry.mesh import Mesh


def _target_faces(mesh: Mesh, target_vertices: int) -> int:
    """Face count to ask the face-driven simplifier for, keeping the mesh's F/V ratio."""
    return max(4, int(round(target_vertices * mesh.n_faces / mesh.n_vertices)))


AGGRESSIVENESS_LADDER = (2.0, 3.0, 5.0, 7.0)
TARGET_SLACK = 1.1  # a result with at most 1.1 * target vertices counts as reaching the target


def _simplify_once(mesh: Mesh, target_vertices: int, aggressiveness: float, preserve_border: bool) -> Mesh:
    import fast_simplification

    from geometry.io import clean_arrays

    points, faces = fast_simplification.simplify(
        np.array(mesh.vertices, dtype=np.float64, order="C"),
        np.array(mesh.faces, dtype=np.int64, order="C"),
        target_count=min(_target_faces(mesh, target_vertices), mesh.n_faces),
        agg=aggressiveness, preserve_border=preserve_border)
    vertices, faces, _, _ = clean_arrays(points, np.asarray(faces, np.int64),
                                         source=f"{mesh.name or 'mesh'} (decimated)")
    return Mesh(vertices, faces, name=f"{mesh.name}-dec{len(vertices)}")


def simplify(mesh: Mesh, target_vertices: int, *, aggressiveness: float | None = None,
             preserve_border: bool = False) -> Mesh:
    """Quadric-error simplification to about `target_vertices` vertices.

    A mesh with at most `target_vertices` vertices is returned unchanged (the same object).
    The simplifier counts faces: it is asked for round(target_vertices * F / V) faces, so
    the vertex count lands near the target (within a few percent on closed meshes).

    Args:
        mesh: (V, 3) vertices, (F, 3) faces.
        target_vertices: wanted vertex count V_s.
        aggressiveness: fast-simplification's `agg` (0-10; higher: faster, more slivers, but
            sure to reach the target). None (default): try AGGRESSIVENESS_LADDER in order and
            keep the first result with at most TARGET_SLACK * target vertices (on real meshes
            agg = 2 avoids the near-zero edges that agg = 7, the library default, leaves,
            but it can stop short of the target on fine meshes).
        preserve_border: forbid collapsing edges that touch an open boundary.
    Returns:
        the simplified `Mesh` named "<name>-dec<V_s>".
    """
    if target_vertices < 4:
        raise ValueError(f"target_vertices must be at least 4, got {target_vertices}")
    if mesh.n_vertices <= target_vertices:
        return mesh
    ladder = AGGRESSIVENESS_LADDER if aggressiveness is None else (float(aggressiveness),)
    for level in ladder:
        result = _simplify_once(mesh, target_vertices, level, preserve_border)
        if result.n_vertices <= TARGET_SLACK * target_vertices:
            break
    return result


def nearest_vertex_map(points: np.ndarray, target: Mesh | np.ndarray) -> np.ndarray:
    """Nearest target vertex of every query point (Euclidean; ties: cKDTree's choice).

    Args:
        points: (N, 3) float query points, e.g. the original mesh's vertices.
        target: the simplified `Mesh`, or its (V_s, 3) vertex array.
    Returns:
        (N,) int64 indices into the target's vertices.
    """
    target_vertices = target.vertices if isinstance(target, Mesh) else np.asarray(target, np.float64)
    _, index = cKDTree(target_vertices).query(np.asarray(points, np.float64), k=1)
    return np.asarray(index, dtype=np.int64)


def barycentric_transfer(points: np.ndarray, target: Mesh) -> sp.csr_matrix:
    """Linear transfer from the target's vertices to the closest surface points of the queries.

    Args:
        points: (N, 3) float query points.
        target: the simplified `Mesh` (V_s vertices).
    Returns:
        (N, V_s) CSR matrix, three non-negative entries per row summing to 1.
    """
    import igl

    points = np.ascontiguousarray(points, np.float64)
    _, face_index, closest = igl.point_mesh_squared_distance(points, target.vertices, target.faces)
    corners = target.faces[face_index]
    weights = igl.barycentric_coordinates(
        np.ascontiguousarray(closest), *(np.ascontiguousarray(target.vertices[corners[:, k]]) for k in range(3)))
    weights = np.where(np.isfinite(weights), weights, 1.0 / 3.0)
    weights = np.clip(weights, 0.0, None)
    total = weights.sum(axis=1, keepdims=True)
    weights = np.where(total > 0, weights / np.where(total > 0, total, 1.0), 1.0 / 3.0)
    rows = np.repeat(np.arange(len(points)), 3)
    return sp.csr_matrix((weights.reshape(-1), (rows, corners.reshape(-1))),
                         shape=(len(points), target.n_vertices))


def decimate(mesh: Mesh, target_vertices: int, **options) -> tuple[Mesh, np.ndarray]:
    """Simplify `mesh` and map every original vertex to a simplified vertex.

    Args:
        mesh: the full mesh (V vertices).
        target_vertices: wanted vertex count (see `simplify`; no-op if V <= target).
        **options: passed to `simplify` (aggressiveness, preserve_border).
    Returns:
        (simplified Mesh with V_s vertices, (V,) int64 `nearest_vertex_map` of the original
        vertices); a per-vertex field f_s (V_s,) on the simplified mesh becomes f_s[map] (V,).
        When no simplification happens the map is the identity.
    """
    simplified = simplify(mesh, target_vertices, **options)
    if simplified is mesh:
        return mesh, np.arange(mesh.n_vertices, dtype=np.int64)
    return simplified, nearest_vertex_map(mesh.vertices, simplified)
