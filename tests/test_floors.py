"""The shape-agnostic floors (methods/floors.py) and their geometry (geometry/extremity.py)."""
from __future__ import annotations

import numpy as np
import pytest

from geometry.extremity import average_geodesic_distance, farthest_point_sources, surface_centroid
from geometry.mesh import Mesh
from methods.registry import create_method
from tests.meshes import icosphere


def stretched(mesh: Mesh, factors=(3.0, 1.0, 1.0), shift=(0.0, 0.0, 0.0)) -> Mesh:
    return Mesh(mesh.vertices * np.asarray(factors) + np.asarray(shift), mesh.faces)


def test_surface_centroid_of_a_shifted_sphere_is_its_centre():
    sphere = stretched(icosphere(3), (1, 1, 1), shift=(2.0, -1.0, 0.5))
    np.testing.assert_allclose(surface_centroid(sphere), [2.0, -1.0, 0.5], atol=1e-12)


def test_centroid_distance_is_flat_on_a_sphere_and_peaks_at_an_ellipsoids_poles():
    sphere = icosphere(3)
    flat = create_method("centroid").predict(sphere)
    assert np.ptp(flat) < 1e-9
    ellipsoid = stretched(sphere, shift=(5.0, 0, 0))
    saliency = create_method("centroid").predict(ellipsoid)
    top = ellipsoid.vertices[np.argsort(-saliency)[:2]]
    np.testing.assert_allclose(np.abs(top[:, 0] - 5.0), [3.0, 3.0], atol=1e-9)


def test_agd_peaks_at_the_ends_of_an_elongated_shape_and_is_lowest_at_its_waist():
    ellipsoid = stretched(icosphere(3))
    agd = average_geodesic_distance(ellipsoid, n_sources=16)
    x = ellipsoid.vertices[:, 0]
    assert abs(x[np.argmax(agd)]) > 2.9
    assert abs(x[np.argmin(agd)]) < 0.5
    np.testing.assert_array_equal(create_method("agd", n_sources=16).predict(ellipsoid), agd)


def test_farthest_point_sources_spread_over_the_surface_and_stop_at_the_vertex_count():
    sphere = icosphere(2)
    sources = farthest_point_sources(sphere.vertices, 6)
    assert len(set(sources.tolist())) == 6
    picked = sphere.vertices[sources]
    gaps = np.linalg.norm(picked[:, None] - picked[None], axis=2) + 10 * np.eye(6)
    assert gaps.min() > 1.0  # six well-separated points on a unit sphere
    assert len(farthest_point_sources(sphere.vertices[:4], 10)) == 4


def test_agd_ignores_sources_on_another_component():
    a, b = icosphere(2), stretched(icosphere(2), (1, 1, 1), shift=(10.0, 0, 0))
    both = Mesh(np.vstack([a.vertices, b.vertices]), np.vstack([a.faces, b.faces + a.n_vertices]))
    agd = average_geodesic_distance(both, n_sources=8)
    assert np.isfinite(agd).all() and agd.max() < 4.0  # no inf, no distance across the gap


def test_agd_refuses_no_sources():
    with pytest.raises(ValueError, match="n_sources"):
        create_method("agd", n_sources=0)
