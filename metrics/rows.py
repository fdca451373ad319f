"""The row selections of a long results table (one row per method, mesh, seed, metric and
condition; `bench.store.RESULT_COLUMNS`) that every table of the protocol starts from."""
from __future__ import annotations

import numpy as np
import pandas as pd


def clean_test_rows(results: pd.DataFrame, *, metric: str | None = None) -> pd.DataFrame:
    """The test split's unperturbed rows (``split == "test"``, ``perturbation == "none"``; a
    column the table lacks is not filtered on).

    Args:
        results: long-format results (method, mesh_id, seed, metric, value, [split, perturbation]).
        metric: keep only this metric's rows, and only those with a finite value (None: every
            metric's rows, NaN values kept, as the aggregates that skip them need).
    Returns:
        The matching rows, in the table's order.
    """
    part = results
    if "split" in part:
        part = part[part["split"] == "test"]
    if "perturbation" in part:
        part = part[part["perturbation"] == "none"]
    if metric is None:
        return part
    part = part[part["metric"] == metric]
    return part[np.isfinite(part["value"].astype(float))]
