"""`Mesh` is immutable all the way down: every cached derived array is read-only, so that no
caller can change what the cache holds (before, `m.face_areas[:] = 0` stuck while `m.area` kept
its value), and each geometric quantity has one home (`geometry.measure`)."""
from __future__ import annotations

from functools import cached_property

import numpy as np
import pytest
import trimesh

from geometry import measure
from geometry.mesh import Mesh


def _mesh() -> Mesh:
    ico = trimesh.creation.icosphere(2)
    vertices = np.asarray(ico.vertices) * np.array([1.0, 0.7, 1.3])
    return Mesh(vertices, ico.faces, name="ellipsoid")


CACHED = sorted(name for name, value in vars(Mesh).items() if isinstance(value, cached_property))


@pytest.mark.parametrize("name", CACHED)
def test_every_cached_array_is_read_only(name):
    mesh = _mesh()
    value = getattr(mesh, name)
    arrays = [value] if isinstance(value, np.ndarray) else (
        [value.data, value.indices, value.indptr] if hasattr(value, "indptr") else [])
    for array in arrays:
        assert not array.flags.writeable, name
        with pytest.raises(ValueError):
            array.flat[0] = 0


def test_the_generated_check_covers_the_arrays_that_matter():
    assert {"face_areas", "face_normals", "edges", "edge_lengths", "vertex_normals", "vertex_faces",
            "face_adjacency", "vertex_gaussian_curvature", "face_centroids"} <= set(CACHED)


def test_writing_a_cached_array_cannot_desynchronise_the_cache():
    mesh = _mesh()
    with pytest.raises(ValueError):
        mesh.face_areas[:] = 0
    assert mesh.area == pytest.approx(float(mesh.face_areas.sum()))


def test_measures_agree_with_trimesh():
    mesh = _mesh()
    reference = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    np.testing.assert_allclose(mesh.face_normals, reference.face_normals, atol=1e-12)
    np.testing.assert_allclose(mesh.face_areas, reference.area_faces, rtol=1e-12)
    np.testing.assert_array_equal(mesh.edges, np.unique(np.sort(reference.edges_unique, axis=1), axis=0))
    np.testing.assert_allclose(np.sort(mesh.edge_lengths), np.sort(reference.edges_unique_length), rtol=1e-12)
    assert mesh.bbox_diagonal == pytest.approx(float(np.linalg.norm(reference.extents)))


def test_a_degenerate_face_has_a_zero_normal_and_no_nan():
    vertices = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]])
    normals = measure.face_normals(vertices, np.array([[0, 1, 2], [0, 1, 3]]))
    np.testing.assert_array_equal(normals, [[0, 0, 0], [0, 0, 1]])
