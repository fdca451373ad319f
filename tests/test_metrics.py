"""Matching, F1 and extraction counted by hand."""
from __future__ import annotations

import numpy as np
import pytest

from metrics.aggregate import bootstrap_mean_ci
from metrics.detection import detection_scores
from metrics.extraction import extract_for_grid, extract_points, normalise_saliency
from metrics.matching import match_points
from metrics.tuning import choose_extraction


def test_one_to_one_matching_prefers_more_pairs_then_shorter():
    # pred 0 is close to both GT; pred 1 only to GT 0. Greedy nearest would match (0,0) and
    # leave pred 1 unmatched; the optimal assignment matches both.
    d = np.array([[0.01, 0.02], [0.03, 0.50]])
    pred, gt = match_points(distances=d, tolerance=0.05)
    assert list(zip(pred.tolist(), gt.tolist(), strict=True)) == [(0, 1), (1, 0)]


def test_scores_by_hand():
    # 3 predictions, 2 GT; pred 0 matches GT 1 (0.01), pred 2 matches GT 0 (0.04); pred 1 is a FP.
    d = np.array([[0.30, 0.01], [0.20, 0.25], [0.04, 0.60]])
    s = detection_scores(distances=d, tolerance=0.05)
    assert (s.tp, s.fp, s.fn) == (2, 1, 0)
    assert s.tpr == 1.0 and s.fdr == pytest.approx(1 / 3) and s.f1 == pytest.approx(4 / 5)
    assert s.mde == pytest.approx(0.025)


def test_unmatched_gt():
    d = np.array([[0.01, 0.2, 0.3]])
    s = detection_scores(distances=d, tolerance=0.05)
    assert (s.tp, s.fp, s.fn) == (1, 0, 2)
    assert s.tpr == pytest.approx(1 / 3) and s.fdr == 0.0 and s.f1 == pytest.approx(0.5)


def test_empty_prediction_is_flagged():
    s = detection_scores(distances=np.zeros((0, 4)), tolerance=0.05)
    assert (s.tp, s.fp, s.fn, s.f1, s.tpr, s.fdr) == (0, 0, 4, 0.0, 0.0, 0.0)
    assert s.empty_prediction and s.mde is None


def test_tolerance_is_inclusive_and_pairs_beyond_are_forbidden():
    d = np.array([[0.05], [0.0500001]])
    assert detection_scores(distances=d[:1], tolerance=0.05).tp == 1
    assert detection_scores(distances=d[1:], tolerance=0.05).tp == 0


def path_distances(n):
    """Geodesics on a path graph of n vertices with unit spacing."""
    positions = np.arange(n, dtype=float)
    return lambda v, within=np.inf: np.abs(positions - positions[v])


def truncated_path_distances(n):
    """As `path_distances`, but inf at and beyond `within`, as a truncated solver returns them."""
    full = path_distances(n)

    def distances(v, within=np.inf):
        d = full(v)
        return np.where(d < within, d, np.inf)
    return distances


def test_greedy_extraction_respects_separation():
    saliency = np.array([0.0, 9.0, 8.0, 1.0, 7.0, 0.5, 6.0, 0.0, 0.0, 0.0])
    # top 50% = 5 candidates: 1, 2, 4, 6, 3; with d=2: 1 ok, 2 too close, 4 ok, 6 ok, 3 too close.
    points = extract_points(saliency=saliency, distance_from=path_distances(10), top_percent=50, min_separation=2)
    assert points.tolist() == [1, 4, 6]
    points = extract_points(saliency=saliency, distance_from=path_distances(10), top_percent=50, min_separation=3)
    assert points.tolist() == [1, 4]
    # at least one candidate even for a tiny t
    assert extract_points(saliency=saliency, distance_from=path_distances(10), top_percent=0.01,
                          min_separation=1).tolist() == [1]


def test_extraction_needs_distances_only_below_the_separation():
    rng = np.random.default_rng(1)
    saliency = rng.random(300)
    grids = [extract_for_grid(saliency=saliency, distance_from=dist, top_percents=(2, 10, 40),
                              min_separations=(1, 3, 8))
             for dist in (path_distances(300), truncated_path_distances(300))]
    assert {k: v.tolist() for k, v in grids[0].items()} == {k: v.tolist() for k, v in grids[1].items()}


def test_grid_extraction_equals_individual_runs():
    rng = np.random.default_rng(0)
    saliency = rng.random(200)
    dist = path_distances(200)
    grid = extract_for_grid(saliency=saliency, distance_from=dist, top_percents=(1, 5, 20), min_separations=(2, 7))
    for (t, d), points in grid.items():
        assert points.tolist() == extract_points(saliency=saliency, distance_from=dist, top_percent=t,
                                                 min_separation=d).tolist()


def test_normalise_rejects_nan():
    with pytest.raises(ValueError, match="non-finite"):
        normalise_saliency(np.array([0.0, np.nan]))
    assert normalise_saliency(np.array([2.0, 2.0])).tolist() == [0.0, 0.0]


def test_choose_extraction_picks_best_mean_and_breaks_ties_early():
    grids = [{(1, 0.1): 0.5, (2, 0.1): 0.7, (2, 0.2): 0.7}, {(1, 0.1): 0.5, (2, 0.1): 0.3, (2, 0.2): 0.3}]
    tuned = choose_extraction(f1_per_mesh=grids)
    assert tuned.tuned_f1 == pytest.approx(0.5)
    assert (tuned.top_percent, tuned.min_separation) == (1, 0.1)


def test_bootstrap_ci_brackets_mean_and_shrinks():
    rng = np.random.default_rng(1)
    small = bootstrap_mean_ci(values=rng.random(10), seed=0)
    large = bootstrap_mean_ci(values=rng.random(1000), seed=0)
    assert small.low <= small.mean <= small.high
    assert (large.high - large.low) < (small.high - small.low)
    assert bootstrap_mean_ci(values=np.array([0.3]), seed=0).low == 0.3
    with pytest.raises(ValueError):
        bootstrap_mean_ci(values=np.array([0.1, np.nan]))


# ---- tests aimed at specific wrong implementations (each fails on the bug it names) ----

def test_mde_is_over_matched_pairs_not_nearest_gt():
    from metrics.detection import detection_scores

    # Two predictions near GT 0 (distances 0.01 and 0.03), GT 1 far from both: only the 0.01
    # pair matches; a "nearest GT per prediction" MDE would give (0.01 + 0.03) / 2 = 0.02.
    distances = np.array([[0.01, 0.9], [0.03, 0.8]])
    scores = detection_scores(distances=distances, tolerance=0.05)
    assert scores.tp == 1 and scores.mde == pytest.approx(0.01)
    # One-to-one: the matching may not give the closer GT to both predictions.
    distances = np.array([[0.01, 0.04], [0.02, 0.30]])
    scores = detection_scores(distances=distances, tolerance=0.05)
    assert scores.tp == 2 and scores.mde == pytest.approx((0.04 + 0.02) / 2)


def test_empty_prediction_means_nothing_predicted_not_nothing_matched():
    from metrics.detection import detection_scores

    missed = detection_scores(distances=np.array([[0.5, 0.6]]), tolerance=0.05)
    assert missed.tp == 0 and not missed.empty_prediction and missed.fdr == 1.0 and missed.mde is None
    empty = detection_scores(distances=np.zeros((0, 2)), tolerance=0.05)
    assert empty.empty_prediction and empty.fdr == 0.0 and empty.tpr == 0.0 and empty.f1 == 0.0


def test_matching_never_keeps_a_pair_beyond_the_tolerance():
    from metrics.matching import match_points

    # The minimum-total-distance full assignment pairs (0, 1) at 0.06 > r: it must be dropped.
    distances = np.array([[0.04, 0.06], [0.03, 0.50]])
    pred, gt = match_points(distances=distances, tolerance=0.05)
    assert (distances[pred, gt] <= 0.05).all() and len(pred) == 1
    # Maximum cardinality first: two allowed pairs beat one cheaper pair.
    distances = np.array([[0.01, 0.045], [0.04, np.inf]])
    pred, gt = match_points(distances=distances, tolerance=0.05)
    assert sorted(zip(pred.tolist(), gt.tolist(), strict=True)) == [(0, 1), (1, 0)]
    assert len(match_points(distances=np.zeros((0, 3)), tolerance=0.05)[0]) == 0
    assert len(match_points(distances=np.full((2, 2), np.inf), tolerance=0.05)[0]) == 0


def test_choose_extraction_takes_the_best_mean_cell():
    from metrics.tuning import choose_extraction

    grid = [{(1.0, 0.1): 0.2, (2.0, 0.1): 0.9, (3.0, 0.1): 0.5},
            {(1.0, 0.1): 0.4, (2.0, 0.1): 0.7, (3.0, 0.1): 0.6}]
    tuned = choose_extraction(f1_per_mesh=grid)
    assert (tuned.top_percent, tuned.min_separation) == (2.0, 0.1) and tuned.tuned_f1 == pytest.approx(0.8)
    ties = [{(1.0, 0.1): 0.5, (2.0, 0.1): 0.5}]
    assert choose_extraction(f1_per_mesh=ties).top_percent == 1.0  # ties: the earliest cell


def test_scores_without_ground_truth_and_without_reachable_pairs():
    from metrics.detection import detection_scores

    no_gt = detection_scores(distances=np.zeros((3, 0)), tolerance=0.05)
    assert (no_gt.tp, no_gt.fp, no_gt.fn, no_gt.tpr, no_gt.fdr, no_gt.f1) == (0, 3, 0, 0.0, 1.0, 0.0)
    unreachable = detection_scores(distances=np.full((2, 2), np.inf), tolerance=0.05)
    assert unreachable.tp == 0 and unreachable.fn == 2 and unreachable.mde is None
