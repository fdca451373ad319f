"""One-to-one matching of predicted and ground-truth points (docs/protocol.md section 4)."""
from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment


def match_points(*, distances: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-cost one-to-one matching with pairs beyond the tolerance forbidden.

    Forbidden pairs get a cost larger than any sum of allowed costs, so the assignment first
    maximises the number of allowed pairs and then minimises their total distance.

    Args:
        distances: (P, G) distance from each predicted point (rows) to each GT point (columns),
            normalised; inf allowed (unreachable).
        tolerance: r; pairs with distance > r cannot match.
    Returns:
        pred_index (M,), gt_index (M,) int64 of the matched pairs, sorted by pred_index.
    """
    distances = np.asarray(distances, dtype=np.float64)
    if distances.ndim != 2:
        raise ValueError(f"distances must be (P, G), got shape {distances.shape}")
    allowed = distances <= tolerance
    if not allowed.any():
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    forbidden_cost = (float(np.max(distances[allowed])) + 1.0) * (min(distances.shape) + 1)
    cost = np.where(allowed, distances, forbidden_cost)
    rows, cols = linear_sum_assignment(cost)
    keep = allowed[rows, cols]
    return rows[keep].astype(np.int64), cols[keep].astype(np.int64)
