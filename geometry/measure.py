"""Areas, lengths and angles of triangle meshes."""
from __future__ import annotations

import numpy as np


def face_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Triangle areas.

    Args:
        vertices: (V, 3) float64.
        faces: (F, 3) int64.
    Returns:
        (F,) float64 areas.
    """
    tri = vertices[faces]
    return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)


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
