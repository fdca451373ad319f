"""Synthetic v3 (shapes/synthetic/v3.py) and its simulated annotation study (annotators.py)."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from shapes.catalog import canonical_dataset, load_samples
from shapes.errors import DatasetError
from shapes.statistics import REAL_PER_CLASS, real_class
from shapes.synthetic.annotators import StudyParams, edge_graph, simulate_study, vertex_areas
from shapes.synthetic.meshing import Reject
from shapes.synthetic.v3 import CATEGORIES, CLASS_SALIENCE_SHIFT, SALIENCE, V3Options, class_salience, generate_shape


def _sphere(subdivisions: int = 3):
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions)
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


def _poles(v):
    return np.array([int(np.argmax(v[:, 2])), int(np.argmin(v[:, 2]))])


def test_a_candidate_everyone_clicks_without_noise_is_a_gt_point_with_every_vote():
    v, f = _sphere()
    params = StudyParams(n_annotators=10, diligence_sd=0.0, preference_sd=0.0, click_sigma=1e-6, stray_rate=0.0)
    result = simulate_study(np.random.default_rng(0), v, f, _poles(v), ("extremity", "extremity"),
                            {"extremity": 1.0 - 1e-12}, params)
    assert sorted(result.gt_points.tolist()) == sorted(_poles(v).tolist())
    assert result.gt_votes.tolist() == [10, 10] and len(result.clicks) == 20
    assert result.distribution.max() == 1.0 and result.distribution.min() >= 0.0
    assert result.distribution[_poles(v)].min() == 1.0


def test_a_point_below_the_consensus_share_is_dropped_and_its_votes_count_people_not_clicks():
    v, f = _sphere()
    equator = int(np.argmin(np.abs(v[:, 2]) + np.abs(v[:, 1])))
    candidates = np.array([*_poles(v), equator])
    params = StudyParams(n_annotators=30, diligence_sd=0.0, preference_sd=0.0, click_sigma=1e-6, stray_rate=0.0,
                         min_share=0.5)
    result = simulate_study(np.random.default_rng(1), v, f, candidates, ("extremity", "extremity", "minor"),
                            {"extremity": 1.0 - 1e-12, "minor": 0.05}, params)
    assert equator not in result.gt_points and len(result.gt_points) == 2
    # two candidates on the same vertex: each annotator clicks twice there, and votes once
    doubled = simulate_study(np.random.default_rng(2), v, f, np.array([*_poles(v), _poles(v)[0]]),
                             ("extremity",) * 3, {"extremity": 1.0 - 1e-12}, params)
    assert doubled.gt_votes.tolist() == [30, 30] and len(doubled.clicks) == 90


def test_clicks_scatter_by_the_placement_noise_and_the_consensus_point_stays_near_the_candidate():
    v, f = _sphere(4)
    scale = np.sqrt(vertex_areas(v, f).sum())
    params = StudyParams(n_annotators=40, diligence_sd=0.0, preference_sd=0.0, click_sigma=0.03, stray_rate=0.0)
    result = simulate_study(np.random.default_rng(3), v, f, _poles(v), ("extremity", "joint"),
                            {"extremity": 1.0 - 1e-12, "joint": 1.0 - 1e-12}, params)
    top = v[_poles(v)[0]]
    clicked = v[result.clicks[:, 1]]
    clicked = clicked[clicked[:, 2] > 0]
    spread = np.linalg.norm(clicked - top, axis=1) / scale
    assert len(clicked) == 40 and 0.01 < np.median(spread) < 0.06
    assert len(np.unique(clicked, axis=0)) > 10
    gt_top = [g for g in result.gt_points if v[g, 2] > 0]
    assert len(gt_top) == 1 and np.linalg.norm(v[gt_top[0]] - top) / scale < 0.04


def test_a_study_with_fewer_than_two_consensus_points_rejects_the_shape():
    v, f = _sphere()
    params = StudyParams(n_annotators=5, diligence_sd=0.0, preference_sd=0.0, stray_rate=0.0)
    with pytest.raises(Reject):
        simulate_study(np.random.default_rng(4), v, f, _poles(v), ("minor", "minor"), {"minor": 1e-9}, params)


def test_the_edge_graph_holds_each_edge_once_each_way():
    v, f = _sphere()
    graph = edge_graph(v, f)
    assert graph.nnz == 2 * len(trimesh.Trimesh(v, f, process=False).edges_unique)
    assert abs(graph - graph.T).max() == 0.0


@pytest.fixture(scope="module")
def v3_shapes():
    return [generate_shape(i) for i in (0, 16, 17, 18, 19)]


@pytest.mark.slow
def test_v3_shapes_carry_votes_and_a_click_distribution(v3_shapes):
    assert len(CATEGORIES) == 20 and {"bust", "teddy", "armadillo", "bearing"} <= set(CATEGORIES)
    for shape in v3_shapes:
        mesh = trimesh.Trimesh(shape.vertices, shape.faces, process=False)
        assert mesh.is_watertight and len(mesh.split(only_watertight=False)) == 1, shape.mesh_id
        assert mesh.euler_number == (0 if shape.category == "bearing" else 2), shape.mesh_id
        assert len(shape.gt_votes) == len(shape.gt_points) >= 2
        assert shape.gt_votes.min() >= np.ceil(0.3 * 24) and shape.gt_votes.max() <= 24
        assert shape.gt_distribution.shape == (len(shape.vertices),) and shape.gt_distribution.max() == 1.0
        assert (shape.gt_distribution[shape.gt_points] > 0.2).all(), shape.mesh_id


def test_the_classes_are_the_real_collections_and_their_shifts_move_every_salience_but_minor():
    assert {real_class(c) for c in CATEGORIES} == set(REAL_PER_CLASS) | {None}
    assert [c for c in CATEGORIES if real_class(c) is None] == ["vase"]
    assert set(CLASS_SALIENCE_SHIFT) <= set(CATEGORIES)
    from shapes.synthetic import v3

    before = dict(v3.CLASS_SALIENCE_SHIFT)
    try:
        v3.CLASS_SALIENCE_SHIFT["human"] = np.log(3.0)  # odds x 3
        shifted = class_salience("human")
    finally:
        v3.CLASS_SALIENCE_SHIFT.clear()
        v3.CLASS_SALIENCE_SHIFT.update(before)
    assert shifted["minor"] == SALIENCE["minor"]
    odds = {k: shifted[k] / (1 - shifted[k]) / (SALIENCE[k] / (1 - SALIENCE[k])) for k in SALIENCE if k != "minor"}
    assert np.allclose(list(odds.values()), 3.0)


@pytest.mark.slow
def test_rules_option_gives_rule_gt_on_the_same_mesh():
    study, rules = generate_shape(17), generate_shape(17, options=V3Options(gt="rules"))
    assert np.array_equal(study.vertices, rules.vertices) and np.array_equal(study.faces, rules.faces)
    assert rules.gt_votes is None and not np.array_equal(study.gt_points, rules.gt_points)


def test_dataset_refs_and_bad_options():
    assert canonical_dataset("synthetic-v3[poses=v2,gt=rules]") == "synthetic-v3[gt=rules,poses=v2]"
    with pytest.raises(DatasetError, match="gt="):
        canonical_dataset("synthetic-v3[gt=votes]")
    with pytest.raises(DatasetError, match="known: gt, poses"):
        canonical_dataset("synthetic-v3[pose=random]")


@pytest.mark.slow
def test_samples_carry_the_study_through_the_cache(tmp_path):
    from bench.cache import GeometryCache

    cache = GeometryCache(tmp_path)
    first = load_samples("synthetic-v3", n_shapes=2, cache=cache)
    again = load_samples("synthetic-v3", n_shapes=2, cache=cache)
    assert cache.hits == 2
    for a, b in zip(first, again, strict=True):
        assert np.array_equal(a.gt_votes, b.gt_votes) and np.array_equal(a.gt_heatmap, b.gt_heatmap)
        assert len(a.gt_votes) == len(a.gt_points)
