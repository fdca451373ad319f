"""Macro averages over meshes with bootstrap confidence intervals (docs/protocol.md section 4)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Summary:
    mean: float
    low: float
    high: float
    n: int


def bootstrap_mean_ci(*, values: np.ndarray, n_resamples: int = 2000, confidence: float = 0.95,
                      seed: int = 0) -> Summary:
    """Mean over meshes and a percentile bootstrap CI of the mean (resampling meshes).

    Args:
        values: (N,) per-mesh values (finite).
        n_resamples: bootstrap resamples.
        confidence: CI level.
        seed: resampling seed (recorded with the run).
    Returns:
        Summary(mean, low, high, n); low = high = mean when N < 2.
    """
    values = np.asarray(values, dtype=np.float64)
    if len(values) == 0:
        raise ValueError("cannot summarise zero values")
    if not np.all(np.isfinite(values)):
        raise ValueError("values contain NaN or inf")
    mean = float(values.mean())
    if len(values) < 2:
        return Summary(mean, mean, mean, len(values))
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(values), size=(n_resamples, len(values)))
    means = values[idx].mean(axis=1)
    alpha = (1.0 - confidence) / 2.0
    low, high = np.quantile(means, [alpha, 1.0 - alpha])
    return Summary(mean, float(low), float(high), len(values))
