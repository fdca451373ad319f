"""One benchmark item: a mesh with its ground-truth Schelling points."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geometry.mesh import Mesh


@dataclass(frozen=True, eq=False)
class Sample:
    """A mesh with ground truth.

    Attributes:
        mesh_id: identifier unique within the dataset.
        category: shape class (used for stratified splits and per-category tables).
        mesh: the mesh.
        gt_points: (K,) int64 ground-truth vertex indices (may be empty for unlabelled data).
        gt_heatmap: (V,) float64 in [0, 1] shipped by the dataset, or None (then it is
            built from the points, see `shapes.heatmap`).
        gt_votes: (K,) how many annotators marked each GT point, or None (the weighted miss
            error of `metrics.misses` needs them).
    """

    mesh_id: str
    category: str
    mesh: Mesh
    gt_points: np.ndarray
    gt_heatmap: np.ndarray | None = None
    gt_votes: np.ndarray | None = None

    def __post_init__(self) -> None:
        points = np.asarray(self.gt_points, dtype=np.int64).reshape(-1)
        points.setflags(write=False)
        object.__setattr__(self, "gt_points", points)
        if self.gt_heatmap is not None:
            heat = np.asarray(self.gt_heatmap, dtype=np.float64).reshape(-1)
            if len(heat) != self.mesh.n_vertices:
                raise ValueError(f"{self.mesh_id}: heat map has {len(heat)} values for "
                                 f"{self.mesh.n_vertices} vertices")
            heat.setflags(write=False)
            object.__setattr__(self, "gt_heatmap", heat)
        if self.gt_votes is not None:
            votes = np.asarray(self.gt_votes, dtype=np.float64).reshape(-1)
            if len(votes) != len(points) or not np.all(np.isfinite(votes)) or np.any(votes < 0):
                raise ValueError(f"{self.mesh_id}: {len(votes)} vote counts for {len(points)} GT points "
                                 f"(they must be finite and non-negative)")
            votes.setflags(write=False)
            object.__setattr__(self, "gt_votes", votes)

    @property
    def n_vertices(self) -> int:
        """V, the mesh's vertex count (what a stored (V,) saliency map is checked against)."""
        return self.mesh.n_vertices

    @property
    def n_faces(self) -> int:
        return self.mesh.n_faces

    @property
    def content_hash(self) -> str:
        """The mesh's `Mesh.content_hash`."""
        return self.mesh.content_hash

    @property
    def has_heatmap(self) -> bool:
        return self.gt_heatmap is not None

    def load(self) -> Sample:
        """The sample itself: a Sample held in memory is its own source (`shapes.sample_record`)."""
        return self
