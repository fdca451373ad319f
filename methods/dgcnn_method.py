"""DGCNN per-vertex regressors: plain (per-point BCE) and SPHM (region-aware loss)."""
from __future__ import annotations

from methods.learning.method import LearnedMethod


class DGCNN(LearnedMethod, registered="dgcnn"):
    """DGCNN (k = 20) trained with a per-point BCE on binary GT vertices (Table 1, plain row)."""


class DGCNNSPHM(LearnedMethod, registered="dgcnn-sphm"):
    """DGCNN regressing the GT heat map with the region-aware loss (Table 1, * row)."""
