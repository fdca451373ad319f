"""Tests of the synthetic v1 generator (shapes/synthetic/v1.py).

Fast: two shapes per category (indices 0 .. 2 * len(CATEGORIES) - 1, generated once per module)
plus a few single shapes for the determinism checks.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
import trimesh

from shapes.synthetic.shape import SyntheticShape
from shapes.synthetic.v1 import CATEGORIES, CATEGORY_DESCRIPTIONS, generate_dataset, generate_shape

N_SAMPLE = 2 * len(CATEGORIES)
GENUS = {"mug": (1, 2)}  # every other category is genus 0


@pytest.fixture(scope="module")
def shapes() -> list[SyntheticShape]:
    return [generate_shape(i) for i in range(N_SAMPLE)]


def _trimesh(s: SyntheticShape) -> trimesh.Trimesh:
    return trimesh.Trimesh(s.vertices, s.faces, process=False)


def test_categories_and_descriptions():
    assert isinstance(CATEGORIES, tuple) and 5 <= len(CATEGORIES) <= 6
    assert len(set(CATEGORIES)) == len(CATEGORIES)
    assert set(CATEGORY_DESCRIPTIONS) == set(CATEGORIES)
    assert all(isinstance(d, str) and "GT" in d for d in CATEGORY_DESCRIPTIONS.values())


def test_every_category_appears_in_order(shapes):
    assert [s.category for s in shapes] == [CATEGORIES[i % len(CATEGORIES)] for i in range(N_SAMPLE)]
    assert {s.category for s in shapes} == set(CATEGORIES)
    for i, s in enumerate(shapes):
        assert s.mesh_id == f"{s.category}-{i:04d}"
        assert re.fullmatch(r"[a-z]+-\d{4}", s.mesh_id)


def test_array_types(shapes):
    for s in shapes:
        assert s.vertices.dtype == np.float64 and s.vertices.ndim == 2 and s.vertices.shape[1] == 3
        assert s.faces.dtype == np.int64 and s.faces.ndim == 2 and s.faces.shape[1] == 3
        assert s.gt_points.dtype == np.int64 and s.gt_points.ndim == 1
        assert np.isfinite(s.vertices).all()
        assert not s.vertices.flags.writeable and not s.faces.flags.writeable


def test_face_counts(shapes):
    for s in shapes:
        assert 800 <= len(s.faces) <= 9000, (s.mesh_id, len(s.faces))


def test_watertight_oriented_manifold(shapes):
    for s in shapes:
        m = _trimesh(s)
        assert m.is_watertight and m.is_winding_consistent, s.mesh_id
        assert m.volume > 0, s.mesh_id  # oriented outward
        assert m.body_count == 1, s.mesh_id
        # edge-manifold: every undirected edge is shared by exactly two faces
        _, counts = np.unique(np.sort(m.edges, axis=1), axis=0, return_counts=True)
        assert (counts == 2).all(), s.mesh_id
        genus = (2 - m.euler_number) // 2
        assert genus in GENUS.get(s.category, (0,)), (s.mesh_id, genus)


def test_no_degenerate_faces_or_duplicate_vertices(shapes):
    for s in shapes:
        f = s.faces
        assert f.min() == 0 and f.max() == len(s.vertices) - 1  # no unreferenced vertices at the end
        assert len(np.unique(f)) == len(s.vertices)  # every vertex is used
        assert ((f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])).all()
        m = _trimesh(s)
        diag = np.linalg.norm(s.vertices.max(0) - s.vertices.min(0))
        assert m.area_faces.min() > 1e-10 * diag**2, s.mesh_id
        assert len(np.unique(s.vertices, axis=0)) == len(s.vertices), s.mesh_id


def test_gt_points(shapes):
    for s in shapes:
        gt = s.gt_points
        assert 2 <= len(gt) <= 10, s.mesh_id
        assert len(np.unique(gt)) == len(gt)
        assert gt.min() >= 0 and gt.max() < len(s.vertices)
        pts = s.vertices[gt]
        d = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(len(gt)) * 1e9
        assert d.min() >= 0.05 * np.sqrt(_trimesh(s).area), s.mesh_id


def test_determinism_same_seed():
    a, b = generate_shape(4, seed=3), generate_shape(4, seed=3)
    assert a.mesh_id == b.mesh_id and a.category == b.category
    assert np.array_equal(a.vertices, b.vertices)
    assert np.array_equal(a.faces, b.faces)
    assert np.array_equal(a.gt_points, b.gt_points)


def test_different_seed_differs(shapes):
    other = generate_shape(0, seed=1)
    assert other.category == shapes[0].category
    assert other.vertices.shape != shapes[0].vertices.shape or not np.allclose(other.vertices, shapes[0].vertices)


def test_independent_of_dataset_size(shapes):
    s = generate_shape(1, n_shapes=2)
    assert np.array_equal(s.vertices, shapes[1].vertices)
    assert np.array_equal(s.gt_points, shapes[1].gt_points)


def test_generate_dataset_matches_generate_shape(shapes):
    data = generate_dataset(3, seed=0)
    assert [s.mesh_id for s in data] == [s.mesh_id for s in shapes[:3]]
    for s, t in zip(data, shapes[:3], strict=True):
        assert np.array_equal(s.vertices, t.vertices) and np.array_equal(s.faces, t.faces)


def test_index_out_of_range():
    with pytest.raises(IndexError):
        generate_shape(10, n_shapes=10)
    with pytest.raises(IndexError):
        generate_shape(-1)
