"""PointNet++ (SSG) per-vertex regressors: plain (per-point BCE) and SPHM (region-aware loss)."""
from __future__ import annotations

from methods.learning.method import LearnedMethod


class PointNet2(LearnedMethod):
    """PointNet++ trained with a per-point BCE on binary GT vertices (paper Table 1, plain row)."""

    name = "pointnet2"
    model_kind = "pointnet2"
    loss_kind = "bce"


class PointNet2SPHM(LearnedMethod):
    """PointNet++ regressing the GT heat map with the region-aware loss (Table 1, * row)."""

    name = "pointnet2-sphm"
    model_kind = "pointnet2"
    loss_kind = "region"
