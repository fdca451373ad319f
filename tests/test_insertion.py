"""Landmarks made vertices (`geometry.insertion`): analytic truths on a two-triangle square and
an icosphere: positions exact, old vertices and orientation kept, area and topology unchanged."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from geometry.insertion import insert_surface_points
from geometry.mesh import Mesh
from geometry.topology import euler_characteristic


def square() -> Mesh:
    vertices = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    return Mesh(vertices, np.array([[0, 1, 2], [0, 2, 3]]), name="square")


def _normals(mesh: Mesh) -> np.ndarray:
    tri = mesh.vertices[mesh.faces]
    return np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])


def test_a_point_inside_a_face_splits_it_into_three_at_the_point():
    mesh, ids = insert_surface_points(square(), [0], [[0.2, 0.3, 0.5]])
    assert ids.tolist() == [4] and mesh.n_vertices == 5 and mesh.n_faces == 4
    np.testing.assert_array_equal(mesh.vertices[4], [0.2 * 0 + 0.3 * 1 + 0.5 * 1, 0.5, 0.0])
    np.testing.assert_array_equal(mesh.vertices[:4], square().vertices)
    assert mesh.area == pytest.approx(1.0, abs=1e-15) and (_normals(mesh)[:, 2] > 0).all()


def test_a_point_on_the_shared_edge_splits_both_faces_without_a_crack():
    mesh, ids = insert_surface_points(square(), [0], [[0.5, 0.0, 0.5]])  # the diagonal's midpoint
    assert ids.tolist() == [4] and mesh.n_faces == 4
    np.testing.assert_allclose(mesh.vertices[4], [0.5, 0.5, 0.0], atol=1e-15)
    edges = np.sort(np.concatenate([mesh.faces[:, [0, 1]], mesh.faces[:, [1, 2]], mesh.faces[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert counts.max() == 2 and (counts == 2).sum() == 4  # the four spokes are interior, the rim is boundary
    assert mesh.area == pytest.approx(1.0, abs=1e-15) and (_normals(mesh)[:, 2] > 0).all()


def test_a_point_at_a_corner_is_that_corner():
    mesh, ids = insert_surface_points(square(), [1, 0], [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    assert ids.tolist() == [3, 0] and mesh.n_vertices == 4 and mesh.n_faces == 2


def test_points_in_one_face_land_in_the_pieces_an_earlier_one_made():
    weights = [[0.6, 0.2, 0.2], [0.2, 0.6, 0.2], [0.1, 0.1, 0.8]]
    mesh, ids = insert_surface_points(square(), [0, 0, 0], weights)
    corners = square().vertices[[0, 1, 2]]
    np.testing.assert_allclose(mesh.vertices[ids], np.asarray(weights) @ corners, atol=0)
    assert len(set(ids.tolist())) == 3 and mesh.n_faces == 2 + 3 * 2


def test_an_icosphere_stays_closed_with_the_same_topology_and_area():
    sphere = trimesh.creation.icosphere(subdivisions=2)
    mesh = Mesh(sphere.vertices, sphere.faces, name="ico")
    rng = np.random.default_rng(0)
    faces = rng.integers(0, mesh.n_faces, 30)
    weights = rng.dirichlet([1, 1, 1], 30)
    weights[:5, 0] = 0.0  # five on an edge
    weights[:5] /= weights[:5].sum(1, keepdims=True)
    out, ids = insert_surface_points(mesh, faces, weights)
    expected = np.einsum("kj,kjd->kd", weights, mesh.vertices[mesh.faces[faces]])
    assert np.abs(out.vertices[ids] - expected).max() <= 1e-9 * np.sqrt(mesh.area)
    assert euler_characteristic(out.faces, out.n_vertices) == 2
    assert trimesh.Trimesh(out.vertices, out.faces, process=False).is_watertight
    assert out.area == pytest.approx(mesh.area, rel=1e-12)
    np.testing.assert_array_equal(out.vertices[:mesh.n_vertices], mesh.vertices)


def test_weights_off_by_rounding_are_clamped_and_normalised_and_bad_input_is_refused():
    mesh, ids = insert_surface_points(square(), [0], [[0.5005, -0.0005, 0.5005]])  # KeypointNet allows 1e-3
    assert (_normals(mesh)[:, 2] > 0).all() and mesh.area == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(mesh.vertices[ids[0]], [0.5, 0.5, 0.0], atol=1e-12)  # on the diagonal
    with pytest.raises(ValueError, match="finite"):
        insert_surface_points(square(), [0], [[np.nan, 0.5, 0.5]])
    flat = Mesh(np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2], [0, 1, 3]]), name="f")
    with pytest.raises(ValueError, match="face 0 has no area"):
        insert_surface_points(flat, [0], [[0.2, 0.3, 0.5]])
