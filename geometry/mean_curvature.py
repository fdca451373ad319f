"""Per-vertex mean curvature (the input of MSG, Lee et al. 2005, who use Meyer et al. 2003).

Estimator: the discrete Laplace-Beltrami operator of Meyer, Desbrun, Schroeder, Barr,
"Discrete Differential-Geometry Operators for Triangulated 2-Manifolds" (2003), eq. (8):
the cotangent Laplacian divided by the mixed Voronoi area,

    K(v) = (1 / (2 A_mixed(v))) * sum_j (cot a_vj + cot b_vj) (x_j - x_v) = -2 H(v) n(v),

built from libigl's `cotmatrix` (which already carries the factor 1/2) and
`massmatrix(..., MASSMATRIX_TYPE_VORONOI)` (the mixed Voronoi area of Meyer et al.). Then
|H| = 0.5 * |K| and the sign is + where K points against the outward area-weighted vertex
normal (convex: H > 0; a sphere of radius r gives H = 1/r).

Robustness on real meshes:
- boundary vertices: the operator there measures the curvature of the boundary curve, not of
  the surface; their value is replaced by the mean over interior one-ring neighbours, spread
  inward-out over boundary vertices whose neighbours are all on the boundary
  (`boundary="interior_mean"`); `boundary="raw"` keeps the operator's value;
- vertices with a (near-)zero mixed area get the floor `1e-12 * mean area`;
- non-finite results (from degenerate triangles) become 0; vertices with no usable normal get
  the sign +.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from geometry.mesh import Mesh

BOUNDARY_MODES = ("interior_mean", "raw")


def boundary_vertices(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """(V,) bool: vertices on an edge used by exactly one face.

    Args:
        faces: (F, 3) int64.
        n_vertices: V.
    """
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    keys, counts = np.unique(edges[:, 0] * np.int64(n_vertices) + edges[:, 1], return_counts=True)
    single = keys[counts == 1]
    on_boundary = np.zeros(n_vertices, dtype=bool)
    on_boundary[single // n_vertices] = True
    on_boundary[single % n_vertices] = True
    return on_boundary


def mean_curvature_normal(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """K(v) = M^-1 L x (Meyer et al. 2003, eq. 8), equal to -2 H n on a smooth surface.

    Args:
        vertices: (V, 3) float64.
        faces: (F, 3) int64.
    Returns:
        (V, 3) float64; rows of vertices without faces are 0.
    """
    import igl

    vertices = np.ascontiguousarray(vertices, np.float64)
    faces = np.ascontiguousarray(faces, np.int64)
    laplacian = igl.cotmatrix(vertices, faces)
    mass = np.zeros(len(vertices))
    voronoi = igl.massmatrix(vertices, faces, igl.MASSMATRIX_TYPE_VORONOI).diagonal()
    mass[:len(voronoi)] = voronoi  # libigl sizes it by the largest index used
    mean_mass = float(np.mean(mass[mass > 0])) if np.any(mass > 0) else 1.0
    mass = np.maximum(mass, 1e-12 * mean_mass)
    normal = np.asarray(laplacian @ vertices) / mass[:, None]
    normal[~np.isfinite(normal).all(axis=1)] = 0.0
    return normal


def _one_ring(faces: np.ndarray, n_vertices: int) -> sp.csr_matrix:
    """(V, V) symmetric 0/1 edge adjacency as CSR."""
    rows = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2], faces[:, 1], faces[:, 2], faces[:, 0]])
    cols = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0], faces[:, 0], faces[:, 1], faces[:, 2]])
    adjacency = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n_vertices, n_vertices))
    adjacency.data[:] = 1.0
    return adjacency


def fill_from_neighbours(values: np.ndarray, known: np.ndarray, adjacency: sp.csr_matrix,
                         *, max_rounds: int = 64) -> np.ndarray:
    """Give each unknown vertex the mean of its known one-ring neighbours, in rounds.

    A round fills every unknown vertex with at least one known neighbour; the filled ones
    become known for the next round. Vertices still unknown after `max_rounds` get 0.

    Args:
        values: (V,) float64; entries where `known` is False are ignored.
        known: (V,) bool.
        adjacency: (V, V) CSR 0/1 adjacency.
    Returns:
        (V,) float64.
    """
    out = np.where(known, values, 0.0).astype(np.float64)
    known = known.copy()
    for _ in range(max_rounds):
        if known.all():
            break
        weights = known.astype(np.float64)
        counts = adjacency @ weights
        sums = adjacency @ (out * weights)
        fill = ~known & (counts > 0)
        if not fill.any():
            break
        out[fill] = sums[fill] / counts[fill]
        known |= fill
    out[~known] = 0.0
    return out


def mean_curvature(vertices: np.ndarray, faces: np.ndarray, *, boundary: str = "interior_mean") -> np.ndarray:
    """Signed per-vertex mean curvature H (module docstring: estimator and repairs).

    Units are 1 / length: scaling the mesh by s scales H by 1/s.

    Args:
        vertices: (V, 3) float64.
        faces: (F, 3) int64.
        boundary: "interior_mean" (default) or "raw", see the module docstring.
    Returns:
        (V,) float64, finite.
    """
    import igl

    if boundary not in BOUNDARY_MODES:
        raise ValueError(f"boundary must be one of {BOUNDARY_MODES}, got {boundary!r}")
    vertices = np.ascontiguousarray(vertices, np.float64)
    faces = np.ascontiguousarray(faces, np.int64)
    curvature_normal = mean_curvature_normal(vertices, faces)
    normals = igl.per_vertex_normals(vertices, faces, igl.PER_VERTEX_NORMALS_WEIGHTING_TYPE_AREA)
    normals = np.where(np.isfinite(normals), normals, 0.0)
    sign = np.where(np.einsum("ij,ij->i", curvature_normal, normals) > 0, -1.0, 1.0)
    values = 0.5 * np.linalg.norm(curvature_normal, axis=1) * sign
    if boundary == "interior_mean":
        on_boundary = boundary_vertices(faces, len(vertices))
        if on_boundary.any():
            values = fill_from_neighbours(values, ~on_boundary, _one_ring(faces, len(vertices)))
    return np.where(np.isfinite(values), values, 0.0)


def vertex_mean_curvature(mesh: Mesh, *, boundary: str = "interior_mean") -> np.ndarray:
    """(V,) signed mean curvature of `mesh` (see `mean_curvature`)."""
    return mean_curvature(mesh.vertices, mesh.faces, boundary=boundary)
