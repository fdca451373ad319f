"""The type every synthetic generator returns."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SyntheticShape:
    """One generated shape.

    Attributes:
        mesh_id: ``"<category>-<index:04d>"``, e.g. ``"star-0007"``.
        category: one of ``CATEGORIES``.
        vertices: (V, 3) float64.
        faces: (F, 3) int64, outward oriented, watertight, manifold.
        gt_points: (K,) int64 vertex indices of the landmarks (v1: 2 <= K <= 10; v2: 2 <= K <= 40).
        gt_kinds: (K,) the construction's label of each landmark (v2: ``assembly.LANDMARK_KINDS``;
            empty for v1).
    """

    mesh_id: str
    category: str
    vertices: np.ndarray
    faces: np.ndarray
    gt_points: np.ndarray
    gt_kinds: tuple[str, ...] = ()
