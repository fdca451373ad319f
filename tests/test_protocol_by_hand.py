"""Hand-computed cases for the protocol code outside `metrics/`: the per-mesh evaluator,
seed averaging and the CI level, GT heat maps, extraction with ties, splits and losses.

Each test pins a number that one plausible one-line bug would move (see
`tests/benchmarks/mutants.py`, which names the test that must catch each bug).
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from bench.mesh_evaluator import EvalParams, MeshEvaluator
from geometry.mesh import Mesh
from metrics.aggregate import bootstrap_mean_ci
from metrics.extraction import candidate_order, extract_for_grid, extract_points
from reports.summary import summarise
from shapes.heatmap import HeatmapParams, heatmap_from_points
from shapes.sample import Sample
from shapes.splits import stratified_split
from tests.meshes import icosphere

# ---------------------------------------------------------------- the per-mesh evaluator

SQRT_AREA = 14.0  # the sphere is scaled to this sqrt(area), so unnormalised and normalised distances differ 14x


@pytest.fixture(scope="module")
def big_sphere() -> Mesh:
    unit = icosphere(4)
    return Mesh(unit.vertices * (SQRT_AREA / math.sqrt(unit.area)), unit.faces, name="sphere-14")


def great_circle(mesh: Mesh, source: int) -> np.ndarray:
    """(V,) great-circle distances from a vertex of a sphere centred at the origin."""
    v = mesh.vertices
    radius = float(np.linalg.norm(v, axis=1).mean())
    cosine = np.clip(v @ v[source] / (np.linalg.norm(v, axis=1) * np.linalg.norm(v[source])), -1.0, 1.0)
    return radius * np.arccos(cosine)


# per backend: how far its distances may be from the great circle within 0.2 sqrt(area), normalised
# (measured: heat 0.0038, steiner 0.0019, exact 0.0001 at icosphere level 4)
BACKEND_ERROR = {"heat": 0.008, "steiner": 0.004, "exact": 0.001}


@pytest.mark.parametrize("backend", sorted(BACKEND_ERROR))
def test_evaluator_normalises_by_sqrt_area_for_every_backend(big_sphere, backend):
    gt = np.array([0, int(np.argmin(big_sphere.vertices @ big_sphere.vertices[0]))])  # a pole and its antipode
    evaluator = MeshEvaluator(Sample("sphere", "sphere", big_sphere, gt), EvalParams(geodesic=backend))
    assert evaluator.scale == pytest.approx(SQRT_AREA, rel=1e-12)
    truth = great_circle(big_sphere, 0) / SQRT_AREA
    within = 0.2
    field = evaluator.distance_from(0, within)
    near = truth < within - 0.02
    assert near.sum() > 50
    np.testing.assert_allclose(field[near], truth[near], atol=BACKEND_ERROR[backend])
    assert np.all(field[truth > within + 0.02] >= within)  # beyond `within`: at least within (or inf)
    # the GT fields are normalised the same way, up to the largest tolerance of the protocol
    pred = np.flatnonzero((truth > 0.02) & (truth < 0.09))
    gt_distances = evaluator.pred_gt_distances(pred)
    assert gt_distances.shape == (len(pred), 2)
    np.testing.assert_allclose(gt_distances[:, 0], truth[pred], atol=BACKEND_ERROR[backend])
    # one prediction on the pole, one halfway: one match of two GT points -> F1 = 2 * 1 / (2 + 2)
    halfway = int(np.argmin(np.abs(truth - 0.5)))
    result = evaluator.score_points(np.array([0, halfway]))
    assert (result.scores.tp, result.scores.f1, result.scores.tpr, result.scores.fdr) == (1, 0.5, 0.5, 0.5)
    assert result.scores.mde == pytest.approx(0.0, abs=1e-12)


def test_evaluator_separation_is_in_normalised_units(big_sphere):
    """Extraction through the evaluator: d = 0.1 sqrt(area) keeps points 1.4 units apart, not
    0.1 units (14x more points would survive)."""
    evaluator = MeshEvaluator(Sample("sphere", "sphere", big_sphere, np.array([0])), EvalParams(geodesic="exact"))
    saliency = big_sphere.vertices[:, 2].copy()  # highest at the +z pole, a smooth ramp
    points = extract_points(saliency=saliency, distance_from=evaluator.distance_from, top_percent=10.0,
                            min_separation=0.1)
    gaps = np.array([[great_circle(big_sphere, int(a))[int(b)] for b in points] for a in points]) / SQRT_AREA
    off_diagonal = gaps[~np.eye(len(points), dtype=bool)]
    assert off_diagonal.min() >= 0.1 - BACKEND_ERROR["exact"]
    assert 5 <= len(points) <= 12  # a cap of 10% of the sphere holds about 8 discs of radius 0.05 sqrt(area)


# ---------------------------------------------------------------- seed averaging and CI level


def _rows(values_by_mesh_and_seed: dict[str, list[float]]) -> pd.DataFrame:
    return pd.DataFrame([{"method": "m", "mesh_id": mesh, "seed": seed, "metric": "f1", "value": value}
                         for mesh, values in values_by_mesh_and_seed.items() for seed, value in enumerate(values)])


def test_seeds_are_averaged_per_mesh_before_the_bootstrap():
    """Three meshes, two seeds each: per-mesh means 0, 0, 1. n is 3 meshes (not 6 rows), the
    mean 1/3, and the 95% CI [0, 1] (the bootstrap mean is k/3 with k ~ Binomial(3, 1/3):
    P(k = 3) = 1/27 = 3.7% > 2.5%, so the upper 97.5% quantile is 1)."""
    summary = summarise(_rows({"a": [0.0, 0.0], "b": [0.0, 0.0], "c": [1.0, 1.0]}), metrics=("f1",)).iloc[0]
    assert summary["n_f1"] == 3 and summary["seeds"] == 2
    assert summary["f1"] == pytest.approx(1 / 3)
    assert (summary["f1_low"], summary["f1_high"]) == (0.0, 1.0)
    # pooled over seeds the same rows would give n = 6 and the CI of six values
    pooled = bootstrap_mean_ci(values=np.array([0, 0, 0, 0, 1, 1.0]))
    assert pooled.n == 6 and pooled.high < 1.0


def test_ci_level_is_the_stated_confidence():
    """Values 0, 0, 1: at 90% the upper 95% quantile of the bootstrap mean is 2/3 (P(k <= 2) =
    26/27 = 96.3% >= 95%), at 95% it is 1 (96.3% < 97.5%); the lower bound is 0 at both
    (P(k = 0) = 8/27 = 29.6%)."""
    values = np.array([0.0, 0.0, 1.0])
    at95 = bootstrap_mean_ci(values=values, confidence=0.95)
    at90 = bootstrap_mean_ci(values=values, confidence=0.90)
    assert (at95.low, at95.high) == (0.0, 1.0)
    assert (at90.low, at90.high) == (0.0, pytest.approx(2 / 3))


# ---------------------------------------------------------------- GT heat maps


class KnownDistances:
    """A solver stand-in returning given (K, V) distances."""

    def __init__(self, distances: np.ndarray) -> None:
        self.distances = np.asarray(distances, dtype=np.float64)

    def from_sources(self, sources, radius=None) -> np.ndarray:
        return self.distances[: len(sources)]


def _unit_area_mesh(n_vertices: int) -> Mesh:
    """A strip of triangles of total area 1 (sigma is then sigma_factor exactly)."""
    xs = np.arange(n_vertices // 2, dtype=np.float64)
    top, bottom = np.stack([xs, np.ones_like(xs), 0 * xs], 1), np.stack([xs, 0 * xs, 0 * xs], 1)
    vertices = np.concatenate([top, bottom])
    k = len(xs)
    faces = np.array([f for i in range(k - 1) for f in ((i, k + i, k + i + 1), (i, k + i + 1, i + 1))])
    mesh = Mesh(vertices, faces)
    return Mesh(vertices / math.sqrt(mesh.area), faces)


def test_max_heat_map_is_the_gaussian_of_the_nearest_point():
    mesh = _unit_area_mesh(8)
    sigma = 0.03
    d = np.array([[0.0, sigma, 2 * sigma, 3 * sigma, 4 * sigma, np.inf, 0.5, 1.0],
                  [1.0, 1.0, 1.0, 1.0, 0.5 * sigma, np.inf, 0.0, np.inf]])
    heat = heatmap_from_points(mesh, np.array([0, 6]), solver=KnownDistances(d))
    expected = np.exp(-np.minimum(d[0], d[1]) ** 2 / (2 * sigma ** 2))
    np.testing.assert_allclose(heat, expected, rtol=1e-12, atol=1e-300)
    assert heat[1] == pytest.approx(math.exp(-0.5), rel=1e-12) and heat[5] == 0.0


def test_chen_heat_map_cuts_at_three_sigma_weights_clicks_and_min_max_scales():
    mesh = _unit_area_mesh(8)
    sigma = 0.01
    d = np.array([[0.0, sigma, 2.9 * sigma, 3.1 * sigma, 9.0, 9.0, 9.0, 9.0],
                  [9.0, 9.0, 9.0, 9.0, 0.0, sigma, 2.9 * sigma, 3.1 * sigma]])
    heat = heatmap_from_points(mesh, np.array([0, 4]), params=HeatmapParams(style="chen", sigma_factor=sigma),
                               weights=np.array([3.0, 1.0]), solver=KnownDistances(d))
    gauss = lambda x: math.exp(-x ** 2 / 2)  # noqa: E731 - distances in sigma units
    total = np.array([3 * gauss(0), 3 * gauss(1), 3 * gauss(2.9), 0.0, 1 * gauss(0), gauss(1), gauss(2.9), 0.0])
    np.testing.assert_allclose(heat, total / total.max(), rtol=1e-12)
    assert heat[3] == 0.0 and heat[4] == pytest.approx(1 / 3)  # beyond 3 sigma: 0; one click of three: 1/3


def test_heat_map_on_a_sphere_follows_the_geodesic_gaussian(big_sphere):
    """Real geodesics (exact backend): T = exp(-d^2 / (2 sigma^2)), sigma = 0.03 sqrt(area)."""
    from geometry.geodesic import GeodesicSolver

    heat = heatmap_from_points(big_sphere, np.array([0]), solver=GeodesicSolver(big_sphere, backend="exact"))
    truth = np.exp(-great_circle(big_sphere, 0) ** 2 / (2 * (0.03 * SQRT_AREA) ** 2))
    np.testing.assert_allclose(heat, truth, atol=0.02)
    assert heat[0] == 1.0


# ---------------------------------------------------------------- extraction: ties and fractional counts


def test_candidates_break_ties_by_lower_index_and_round_counts_up():
    saliency = np.array([1.0, 3.0, 3.0, 2.0, 3.0])
    np.testing.assert_array_equal(candidate_order(saliency, top_percent=100.0), [1, 2, 4, 3, 0])
    np.testing.assert_array_equal(candidate_order(saliency, top_percent=30.0), [1, 2])  # 1.5 vertices -> 2
    np.testing.assert_array_equal(candidate_order(saliency, top_percent=41.0), [1, 2, 4])  # 2.05 -> 3
    np.testing.assert_array_equal(candidate_order(saliency, top_percent=0.1), [1])  # at least one


def test_flat_map_extraction_is_decided_by_index_alone():
    """A constant map: every vertex ties, so the greedy pass takes the lowest index first and
    then the lowest index far enough from every accepted point; the grid pass agrees."""
    positions = np.arange(10, dtype=np.float64)

    def line_distances(vertex, within):
        return np.abs(positions - positions[vertex])

    points = extract_points(saliency=np.ones(10), distance_from=line_distances, top_percent=100.0, min_separation=3.0)
    np.testing.assert_array_equal(points, [0, 3, 6, 9])
    grid = extract_for_grid(saliency=np.ones(10), distance_from=line_distances, top_percents=(25.0, 100.0),
                            min_separations=(3.0, 2.0))
    np.testing.assert_array_equal(grid[(100.0, 3.0)], [0, 3, 6, 9])
    np.testing.assert_array_equal(grid[(25.0, 3.0)], [0])  # 2.5 -> 3 candidates: 0, 1, 2; only 0 is 3 apart
    np.testing.assert_array_equal(grid[(25.0, 2.0)], [0, 2])  # ... and 0, 2 are 2 apart


# ---------------------------------------------------------------- splits


def _samples(counts: dict[str, int]) -> list[Sample]:
    mesh = icosphere(0)
    return [Sample(f"{cat}-{i:02d}", cat, mesh, np.array([0])) for cat, n in counts.items() for i in range(n)]


def test_split_sizes_round_the_test_share():
    """15% of 10 is 1.5 -> 2 (round half to even: 2), of 7 is 1.05 -> 1, of 2 is 0.3 -> at least 1,
    of 1 -> none; 400 synthetic shapes in 6 categories of 66-67 -> 10 each, 60 in all."""
    parts = stratified_split(_samples({"a": 10, "b": 7, "c": 2, "d": 1}), seed=0)
    test_counts = pd.Series([s.category for s in parts["test"]]).value_counts().to_dict()
    assert test_counts == {"a": 2, "b": 1, "c": 1}
    assert len(parts["train"]) == 20 - 4
    assert len(stratified_split(_samples({"x": 27, "y": 13}), seed=3)["test"]) == 4 + 2  # 4.05 -> 4, 1.95 -> 2


# ---------------------------------------------------------------- losses


def test_bce_loss_by_hand():
    torch = pytest.importorskip("torch")
    from methods.learning.losses import per_point_bce

    logits, target = torch.tensor([0.0, 2.0, -1.0]), torch.tensor([1.0, 0.0, 0.0])
    pos = 10.0 * math.log(2.0)  # positive weight 10 x -log(sigmoid(0))
    negatives = [math.log1p(math.exp(2.0)), math.log1p(math.exp(-1.0))]  # -log(1 - sigmoid(x))
    loss = per_point_bce(logits, target, pos_weight=10.0, offsets=[1, 3])
    assert float(loss) == pytest.approx(0.5 * (pos + 0.5 * sum(negatives)), rel=1e-6)  # per mesh, then over meshes
