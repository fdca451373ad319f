"""Grid search of the extraction parameters (t, d) on the tuning split (PROTOCOL section 3)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

DEFAULT_TOP_PERCENTS = (0.5, 1.0, 2.0, 3.0, 5.0, 10.0)
DEFAULT_SEPARATIONS = (0.05, 0.08, 0.1, 0.15, 0.2)  # times the distance normaliser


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
