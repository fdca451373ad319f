"""The SchellingFormer ablation grid of the paper's Table 2 (torch-free, for the harness).

Rows, in the paper's order: coordinates only; + Gaussian curvature; + GaussDiff; + Laplacian
matrix-guided attention (the full model, the registry's default `schellingformer`).
"""
from __future__ import annotations

from methods.registry import variant_name

#: (label, features, laplacian) per row of Table 2.
ABLATION_GRID: tuple[tuple[str, str, bool], ...] = (
    ("coordinates", "xyz", False),
    ("+ Gaussian", "xyz+gauss", False),
    ("+ GaussDiff", "xyz+gauss+gaussdiff", False),
    ("+ Laplacian", "xyz+gauss+gaussdiff", True),
)
FULL_MODEL = ("xyz+gauss+gaussdiff", True)


def ablation_method_name(features: str, laplacian: bool) -> str:
    """Run-level method name of one ablation row; the full model keeps the plain name."""
    if (features, laplacian) == FULL_MODEL:
        return "schellingformer"
    return variant_name("schellingformer", {"features": features, "laplacian": laplacian})


def ablation_methods() -> list[str]:
    return [ablation_method_name(features, laplacian) for _, features, laplacian in ABLATION_GRID]
