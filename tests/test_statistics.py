"""Dataset statistics (shapes/statistics.py): analytic truths on tiny meshes."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from geometry.geodesic import GeodesicSolver
from geometry.mesh import Mesh
from shapes.sample import Sample
from shapes.statistics import (
    _genus_and_components,
    _min_angles_degrees,
    describe,
    edge_face_counts,
    extremity_flags,
    pose_consistency,
)


def as_mesh(tm: trimesh.Trimesh) -> Mesh:
    return Mesh(np.asarray(tm.vertices, dtype=np.float64), np.asarray(tm.faces, dtype=np.int64))


def test_genus_and_components():
    assert _genus_and_components(as_mesh(trimesh.creation.icosphere(2))) == (0, 1)
    assert _genus_and_components(as_mesh(trimesh.creation.torus(1.0, 0.3))) == (1, 1)
    two = trimesh.util.concatenate([trimesh.creation.icosphere(1),
                                    trimesh.creation.icosphere(1).apply_translation([3, 0, 0])])
    assert _genus_and_components(as_mesh(two)) == (0, 2)


def test_boundary_and_non_manifold_edges():
    tetrahedron = np.array([[0, 1, 2], [0, 3, 1], [1, 3, 2], [2, 3, 0]])
    assert edge_face_counts(tetrahedron) == (0, 0)
    assert edge_face_counts(tetrahedron[1:]) == (3, 0)  # one face off: its three edges are boundary
    book = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])  # three pages on the spine 0-1
    assert edge_face_counts(book) == (6, 1)


def test_min_angles():
    equilateral = Mesh(np.array([[0, 0, 0], [1, 0, 0], [0.5, np.sqrt(3) / 2, 0]], float), np.array([[0, 1, 2]]))
    right = Mesh(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float), np.array([[0, 1, 2]]))
    np.testing.assert_allclose(_min_angles_degrees(equilateral), [60.0])
    np.testing.assert_allclose(_min_angles_degrees(right), [45.0])


def test_tip_of_an_elongated_ellipsoid_is_an_extremity_and_its_side_is_not():
    sphere = trimesh.creation.icosphere(3)
    mesh = Mesh(np.asarray(sphere.vertices) * [0.4, 0.4, 1.5], np.asarray(sphere.faces, dtype=np.int64))
    tip = int(np.argmax(mesh.vertices[:, 2]))
    side = int(np.argmax(mesh.vertices[:, 0] - 5 * np.abs(mesh.vertices[:, 2])))
    flags = extremity_flags(mesh, np.array([tip, side]), GeodesicSolver(mesh))
    assert flags.tolist() == [True, False]


def test_pose_consistency_bounds():
    same = [{"category": "a", "major_axis": [0, 0, 1]}, {"category": "a", "major_axis": [0, 0, -1]}]
    orthogonal = [{"category": "b", "major_axis": [1, 0, 0]}, {"category": "b", "major_axis": [0, 1, 0]}]
    assert pose_consistency(same) == pytest.approx(1.0)
    assert pose_consistency(orthogonal) == pytest.approx(0.0)


def test_describe_summary():
    sphere = as_mesh(trimesh.creation.icosphere(2))
    torus = as_mesh(trimesh.creation.torus(1.0, 0.3))
    samples = [Sample("s", "x", sphere, [0, 5, 9]), Sample("t", "y", torus, [0])]
    summary, rows = describe(samples)
    assert summary["meshes"] == 2 and summary["categories"] == 2
    assert summary["gt_median"] == 2.0 and summary["gt_range"] == "1-3"
    assert summary["not_genus0"] == "1 of 2"
    assert [r["genus"] for r in rows] == [0, 1]
