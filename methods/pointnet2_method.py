"""PointNet++ (SSG) per-vertex regressors: plain (per-point BCE) and SPHM (region-aware loss)."""
from __future__ import annotations

from methods.learning.method import LearnedMethod


class PointNet2(LearnedMethod, registered="pointnet2"):
    """PointNet++ trained with a per-point BCE on binary GT vertices (paper Table 1, plain row)."""


class PointNet2SPHM(LearnedMethod, registered="pointnet2-sphm"):
    """PointNet++ regressing the GT heat map with the region-aware loss (Table 1, * row)."""
