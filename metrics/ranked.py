"""Average precision of score-ranked detections (the KeypointNet protocol, docs/protocols.md).

KeypointNet (You et al., CVPR 2020) ranks every predicted keypoint by its score and walks down
the list: a detection is a true positive when the ground-truth point nearest to it is within
the geodesic threshold and has not been claimed by a higher-ranked detection; otherwise (too
far, or its nearest GT already taken) it is a false positive. It does not fall back to the
second-nearest GT. Precision and recall along the ranking give a VOC-style all-point average
precision (the area under the precision envelope).

Two poolings exist: per mesh (`average_precision`, the suite's rows, averaged over meshes with a
bootstrap CI) and over all detections of a class (`pooled_average_precision`, KeypointNet's
class AP, where a confident false positive on one shape lowers the precision of every other).
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def ranked_true_positives(*, distances: np.ndarray, threshold: float) -> np.ndarray:
    """Greedy nearest-GT labelling of ranked detections.

    Args:
        distances: (P, G) normalised geodesic distances; row i is the detection of rank i
            (most confident first), columns the GT points; inf allowed.
        threshold: a detection within `threshold` (<=) of its nearest GT may claim it.
    Returns:
        (P,) bool: True where the detection of that rank is a true positive.
    """
    distances = np.asarray(distances, dtype=np.float64)
    n_pred, n_gt = distances.shape
    hits = np.zeros(n_pred, dtype=bool)
    if n_gt == 0:
        return hits
    claimed = np.zeros(n_gt, dtype=bool)
    nearest = distances.argmin(axis=1)  # first GT column on ties
    for rank in range(n_pred):
        gt = nearest[rank]
        if distances[rank, gt] <= threshold and not claimed[gt]:
            claimed[gt] = hits[rank] = True
    return hits


def average_precision(*, is_true_positive: np.ndarray, n_gt: int) -> float:
    """VOC all-point AP of one ranked list.

    AP = sum over recall steps of (R_k - R_{k-1}) * max_{j >= k} P_j, with P_k = TP_k / k and
    R_k = TP_k / n_gt after the k-th detection (Everingham et al. 2010, the rule KeypointNet uses).

    Args:
        is_true_positive: (P,) bool in rank order.
        n_gt: number of GT points (> 0).
    Returns:
        AP in [0, 1]; 0 when nothing is detected.
    """
    if n_gt <= 0:
        raise ValueError("average precision needs at least one GT point")
    hits = np.asarray(is_true_positive, dtype=bool)
    if len(hits) == 0:
        return 0.0
    tp = np.cumsum(hits)
    precision = tp / np.arange(1, len(hits) + 1)
    recall = tp / float(n_gt)
    envelope = np.maximum.accumulate(precision[::-1])[::-1]
    recall_steps = np.diff(np.concatenate(([0.0], recall)))
    return float(np.sum(recall_steps * envelope))


def pooled_average_precision(*, scores: Sequence[np.ndarray], true_positives: Sequence[np.ndarray],
                             n_gt: Sequence[int]) -> float:
    """KeypointNet's class AP: every mesh's detections ranked together by score.

    Args:
        scores: per mesh, (P_m,) detection scores (comparable across meshes, e.g. normalised
            saliency).
        true_positives: per mesh, (P_m,) bool from `ranked_true_positives` (claims are per mesh,
            so labelling each mesh on its own equals labelling the pooled list).
        n_gt: per mesh, the GT count.
    Returns:
        AP of the pooled ranking (ties in score: mesh order, then rank within the mesh).
    """
    all_scores = np.concatenate([np.asarray(s, np.float64) for s in scores]) if len(scores) else np.zeros(0)
    all_hits = np.concatenate([np.asarray(t, bool) for t in true_positives]) if len(scores) else np.zeros(0, bool)
    order = np.argsort(-all_scores, kind="stable")
    return average_precision(is_true_positive=all_hits[order], n_gt=int(sum(n_gt)))
