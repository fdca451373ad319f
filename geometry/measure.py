"""Areas, lengths and angles of triangle meshes."""
from __future__ import annotations

import numpy as np


def face_cross(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3) (v1 - v0) x (v2 - v0) of each triangle: the normal scaled by twice the area.

    Args:
        vertices: (V, 3) float64.
        faces: (F, 3) int64.
    """
    return np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])


def unit_rows(vectors: np.ndarray) -> np.ndarray:
    """(N, 3) -> (N, 3) each row divided by its length; a zero row stays zero."""
    length = np.linalg.norm(vectors, axis=1, keepdims=True)
    return np.divide(vectors, length, out=np.zeros_like(vectors, dtype=np.float64), where=length > 0)


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3) unit triangle normals (right-hand rule), zero for a degenerate face."""
    return unit_rows(face_cross(vertices, faces))


def face_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Triangle areas.

    Args:
        vertices: (V, 3) float64.
        faces: (F, 3) int64.
    Returns:
        (F,) float64 areas.
    """
    return 0.5 * np.linalg.norm(face_cross(vertices, faces), axis=1)


def bbox_diagonal(points: np.ndarray) -> float:
    """Length of the axis-aligned bounding-box diagonal of points (N, 3)."""
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))


def unique_edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The undirected edges of a triangle mesh: (E, 2) int64 sorted vertex pairs, in lexicographic
    order, and (3F,) the edge of each face corner's outgoing half-edge (corner i -> i + 1)."""
    half = np.stack([faces, np.roll(faces, -1, axis=1)], axis=-1).reshape(-1, 2)
    edges, inverse = np.unique(np.sort(half, axis=1), axis=0, return_inverse=True)
    return edges.astype(np.int64), inverse.reshape(-1)


def smallest_angles(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) smallest interior angle of each triangle, in radians (0 for a degenerate face)."""
    tri = vertices[faces]
    angles = []
    for i in range(3):
        a = tri[:, (i + 1) % 3] - tri[:, i]
        b = tri[:, (i + 2) % 3] - tri[:, i]
        denom = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
        cos = np.divide((a * b).sum(axis=1), denom, out=np.ones(len(faces)), where=denom > 0)
        angles.append(np.arccos(np.clip(cos, -1.0, 1.0)))
    return np.min(np.stack(angles, axis=1), axis=1)
