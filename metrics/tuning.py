"""Grid search of the extraction parameters (t, d) on the tuning split (docs/protocol.md section 3)."""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

DEFAULT_TOP_PERCENTS = (0.5, 1.0, 2.0, 3.0, 5.0, 10.0)
DEFAULT_SEPARATIONS = (0.05, 0.08, 0.1, 0.15, 0.2)  # times the distance normaliser

# [suite choice] The grid-edge rule: when the chosen t or d lies on the edge of its axis, the
# axis grows outward by one geometric step (x GROWTH, or / GROWTH at the low end), never past
# its hard bound, and the grid is tuned again; up to MAX_EXTENSIONS times, the same for every
# method. A choice that ends on a hard bound is flagged in the report.
T_BOUNDS = (0.1, 50.0)  # percent of the vertices
D_BOUNDS = (0.01, 0.5)  # times the distance normaliser
GROWTH = 1.5
MAX_EXTENSIONS = 8


@dataclass(frozen=True)
class TunedExtraction:
    top_percent: float
    min_separation: float  # in normalised units (times sqrt(area) or the diameter)
    tuned_f1: float  # mean F1 of the chosen cell on the meshes it was tuned on
    grid_f1: dict  # {"t=..,d=..": mean F1}


def choose_extraction(*, f1_per_mesh: Sequence[Mapping[tuple[float, float], float]]) -> TunedExtraction:
    """Pick (t, d) maximising mean F1 over the tuning meshes.

    Args:
        f1_per_mesh: one {(t, d): F1} per tuning mesh, all over the same grid.
    Returns:
        The best cell; ties go to the earliest cell in grid order (smaller t, then smaller d).
    """
    if not f1_per_mesh:
        raise ValueError("no tuning meshes to tune extraction on")
    grid = sorted(f1_per_mesh[0])
    means = {cell: float(np.mean([scores[cell] for scores in f1_per_mesh])) for cell in grid}
    best = max(grid, key=lambda cell: (means[cell], -grid.index(cell)))
    return TunedExtraction(top_percent=best[0], min_separation=best[1], tuned_f1=means[best],
                           grid_f1={f"t={t:g},d={d:g}": v for (t, d), v in means.items()})


def _grow(axis: Sequence[float], chosen: float, bounds: tuple[float, float]) -> tuple[float, ...] | None:
    values = sorted(float(v) for v in axis)
    low, high = bounds
    if chosen == values[-1] and values[-1] < high:
        return (*values, min(_three_digits(values[-1] * GROWTH), high))
    if chosen == values[0] and values[0] > low and len(values) > 1:
        return (max(_three_digits(values[0] / GROWTH), low), *values)
    return None


def _three_digits(value: float) -> float:
    return float(f"{value:.3g}")


def extended_axes(top_percents: Sequence[float], separations: Sequence[float],
                  choice: TunedExtraction) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
    """The grid-edge rule (module constants): the (t, d) axes grown by one step outward where
    `choice` sits on an edge that is not a hard bound; None when nothing grows."""
    t = _grow(top_percents, choice.top_percent, T_BOUNDS)
    d = _grow(separations, choice.min_separation, D_BOUNDS)
    if t is None and d is None:
        return None
    return (t or tuple(sorted(top_percents)), d or tuple(sorted(separations)))


def on_hard_bound(choice: TunedExtraction) -> bool:
    """Whether the chosen t or d lies on its hard bound (the rule could not move past it)."""
    return choice.top_percent in T_BOUNDS or choice.min_separation in D_BOUNDS
