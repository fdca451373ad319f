"""Per-mesh detection scores: TP/FP/FN, TPR, FDR, F1, MDE (docs/protocol.md section 4)."""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from metrics.matching import match_points

#: Direction of each headline metric: True when higher is better.
HIGHER_IS_BETTER = {"f1": True, "tpr": True, "fdr": False, "mde": False}


@dataclass(frozen=True)
class DetectionScores:
    """Scores of one mesh.

    `fdr` is 0 when nothing is predicted and `empty_prediction` flags it; `mde` is None when
    no pair matched (it is then left out of averages rather than becoming NaN).
    """

    n_pred: int
    n_gt: int
    tp: int
    fp: int
    fn: int
    tpr: float
    fdr: float
    f1: float
    mde: float | None
    empty_prediction: bool

    def as_dict(self) -> dict:
        return asdict(self)


def detection_scores(*, distances: np.ndarray, tolerance: float) -> DetectionScores:
    """Scores from the (pred x GT) normalised distance matrix.

    Args:
        distances: (P, G) normalised geodesic distances, rows predicted points, columns GT.
        tolerance: r, the matching tolerance.
    Returns:
        DetectionScores with TPR = TP/|GT|, FDR = FP/|pred|, F1 = 2TP/(|pred|+|GT|),
        MDE = mean distance over matched pairs.
    """
    distances = np.asarray(distances, dtype=np.float64)
    n_pred, n_gt = distances.shape
    pred_idx, gt_idx = match_points(distances=distances, tolerance=tolerance)
    tp = len(pred_idx)
    return DetectionScores(
        n_pred=n_pred, n_gt=n_gt, tp=tp, fp=n_pred - tp, fn=n_gt - tp,
        tpr=tp / n_gt if n_gt else 0.0,
        fdr=(n_pred - tp) / n_pred if n_pred else 0.0,
        f1=2.0 * tp / (n_pred + n_gt) if (n_pred + n_gt) else 0.0,
        mde=float(distances[pred_idx, gt_idx].mean()) if tp else None,
        empty_prediction=n_pred == 0,
    )


def tolerance_curve(*, distances: np.ndarray, tolerances) -> list[tuple[float, float]]:
    """[(r, F1 at r)] over a list of tolerances for one mesh."""
    return [(float(r), detection_scores(distances=distances, tolerance=float(r)).f1) for r in tolerances]
