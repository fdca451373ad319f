"""Discrete Gaussian curvature features (SchellingFormer input tokens, docs/protocol.md section 6)."""
from __future__ import annotations

import numpy as np

# How a boundary vertex's deficit is taken: "deficit" keeps 2*pi - sum of angles (libigl and the
# paper's feature: a hole's rim reads as a cone of maximal curvature), "geodesic" takes pi - sum,
# the turning of the boundary curve (discrete geodesic curvature), 0 on a straight rim of a flat
# sheet, so that a hole is no stronger a feature than its rim's bending.
BOUNDARY_RULES = ("deficit", "geodesic")


def boundary_vertex_mask(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """(V,) bool: vertices on an edge that belongs to exactly one face."""
    faces = np.asarray(faces, dtype=np.int64)
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    mask = np.zeros(n_vertices, dtype=bool)
    mask[unique[counts == 1].reshape(-1)] = True
    return mask


def angle_deficit(vertices: np.ndarray, faces: np.ndarray, *, boundary: str = "deficit") -> np.ndarray:
    """Vertex angle deficit K(v) = 2*pi - sum of the triangle angles at v (libigl).

    Not divided by any area: summed over a closed mesh it equals 2*pi*chi (Gauss-Bonnet).
    With ``boundary="deficit"`` boundary vertices keep the same formula, as the paper's feature
    does; ``"geodesic"`` uses pi - sum there (`BOUNDARY_RULES`), so that sum K over the interior
    plus the boundary turning is 2*pi*chi (Gauss-Bonnet with boundary).

    Args:
        vertices: (V, 3) float64.
        faces: (F, 3) int64.
        boundary: a rule of `BOUNDARY_RULES`.
    Returns:
        (V,) float64.
    """
    import igl

    if boundary not in BOUNDARY_RULES:
        raise ValueError(f"unknown boundary rule {boundary!r}; choose from {BOUNDARY_RULES}")
    deficit = np.asarray(igl.gaussian_curvature(np.ascontiguousarray(vertices, np.float64),
                                                np.ascontiguousarray(faces, np.int64)), dtype=np.float64)
    if boundary == "geodesic":
        deficit = deficit - np.pi * boundary_vertex_mask(faces, len(vertices))
    return deficit


def face_gaussian(vertex_curvature: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """G_face: mean of the three vertices' angle deficits. (V,), (F, 3) -> (F,)."""
    return vertex_curvature[faces].mean(axis=1)


def gauss_diff(face_curvature: np.ndarray, patch: np.ndarray) -> np.ndarray:
    """Gdiff_i = |G_face_i - mean of G_face over the 9-face patch| (docs/protocol.md section 6).

    Args:
        face_curvature: (F,) G_face.
        patch: (F, 9) from `geometry.topology.nine_face_patch`, -1 entries ignored.
    Returns:
        (F,) float64; a face with an empty patch gets 0.
    """
    valid = patch >= 0
    values = np.where(valid, face_curvature[np.where(valid, patch, 0)], 0.0)
    counts = valid.sum(axis=1)
    mean = np.divide(values.sum(axis=1), counts, out=face_curvature.copy(), where=counts > 0)
    return np.abs(face_curvature - mean)


def face_features(vertices: np.ndarray, faces: np.ndarray, adjacency: np.ndarray, *, boundary: str = "deficit"):
    """The per-face token features [G_face, Gdiff] of SchellingFormer (docs/protocol.md section 6), with
    the boundary rule of `angle_deficit`.

    Returns:
        (F, 2) float64: column 0 G_face, column 1 Gdiff.
    """
    from geometry.topology import nine_face_patch

    g_face = face_gaussian(angle_deficit(vertices, faces, boundary=boundary), faces)
    return np.stack([g_face, gauss_diff(g_face, nine_face_patch(adjacency))], axis=1)
