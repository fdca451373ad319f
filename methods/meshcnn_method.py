"""MeshCNN per-vertex regressors: plain (per-point BCE) and under the region-aware loss (SPHM), the
latter the DS-Net-style row (Chen et al. 2022 describe DS-Net as MeshCNN regressing the heat map
with the region-aware loss)."""
from __future__ import annotations

from typing import ClassVar

from methods.learning.method import LearnedMethod


class _MeshCNNDeclarations:
    """What the contract checks hold MeshCNN to (`methods.checks`): its five edge features are
    invariant to rigid motion and uniform scaling, and the simplification to the edge budget runs
    in the principal frame, so the map is too; it reads no vertex order except to break exact ties
    (of the simplifier's queue and of the pooling order), so a permutation permutes the map. The
    float32 network moves by rounding under either, hence the tolerances."""

    invariances: ClassVar[tuple[str, ...]] = ("rigid", "translation", "scale")
    vertex_order_dependence: ClassVar[str] = ""
    invariance_tolerance: ClassVar[float] = 1e-4
    permutation_tolerance: ClassVar[float] = 1e-4


class MeshCNN(_MeshCNNDeclarations, LearnedMethod, registered="meshcnn"):
    """MeshCNN's segmentation U-Net trained with a per-point BCE on binary GT vertices (plain row)."""


class MeshCNNSPHM(_MeshCNNDeclarations, LearnedMethod, registered="meshcnn-sphm"):
    """MeshCNN regressing the GT heat map with the region-aware loss (DS-Net-style row)."""
