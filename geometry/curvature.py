"""Discrete Gaussian curvature features (SchellingFormer input tokens, PROTOCOL section 6)."""
from __future__ import annotations

import numpy as np


def angle_deficit(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Vertex angle deficit K(v) = 2*pi - sum of the triangle angles at v (libigl).

    Not divided by any area: summed over a closed mesh it equals 2*pi*chi (Gauss-Bonnet).
    Boundary vertices keep the same formula (no pi correction), as the paper's feature does.

    Args:
        vertices: (V, 3) float64.
        faces: (F, 3) int64.
    Returns:
        (V,) float64.
    """
    import igl

    return np.asarray(igl.gaussian_curvature(np.ascontiguousarray(vertices, np.float64),
                                             np.ascontiguousarray(faces, np.int64)), dtype=np.float64)


def face_gaussian(vertex_curvature: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """G_face: mean of the three vertices' angle deficits. (V,), (F, 3) -> (F,)."""
    return vertex_curvature[faces].mean(axis=1)


def gauss_diff(face_curvature: np.ndarray, patch: np.ndarray) -> np.ndarray:
    """Gdiff_i = |G_face_i - mean of G_face over the 9-face patch| (PROTOCOL section 6).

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


def face_features(vertices: np.ndarray, faces: np.ndarray, adjacency: np.ndarray):
    """The per-face token features [G_face, Gdiff] of SchellingFormer (PROTOCOL section 6).

    Returns:
        (F, 2) float64: column 0 G_face, column 1 Gdiff.
    """
    from geometry.topology import nine_face_patch

    g_face = face_gaussian(angle_deficit(vertices, faces), faces)
    return np.stack([g_face, gauss_diff(g_face, nine_face_patch(adjacency))], axis=1)
