"""MSG (Lee, Varshney, Jacobs 2005) and the mean curvature it is built on.

The contracts every method shares (config, rebuild, pickle, permutation, the declared
invariances) are generated for MSG by tests/test_method_contracts.py; here, what is MSG's own.
Tolerances: the sparse Gaussian averages match the dense brute force to 1e-12 relative; the
axis-aligned variant's invariances as tests/method_checks.py states them.
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
import trimesh

from geometry.mean_curvature import boundary_vertices, mean_curvature
from geometry.mesh import Mesh
from methods.msg import (
    MeshSaliency,
    gaussian_weighted_average,
    gaussian_weighted_averages,
    local_maxima,
    minmax_normalise,
    suppress,
)
from tests import method_checks as checks
from tests.meshes import noisy_ellipsoid, spiky_sphere


def dense_gaussian_average(points, values, sigma, cutoff=2.0):
    """G(v, sigma) written plainly: dense distances, dense weights."""
    d2 = ((points[:, None, :] - points[None, :, :]) ** 2).sum(axis=-1)
    weights = np.exp(-d2 / (2 * sigma**2)) * (d2 <= (cutoff * sigma) ** 2)
    return weights @ values / weights.sum(axis=1)


# -- mean curvature -------------------------------------------------------------------------

@pytest.mark.parametrize("radius", [0.5, 2.0])
def test_mean_curvature_of_sphere_is_inverse_radius(radius):
    sphere = trimesh.creation.icosphere(4, radius=radius)
    h = mean_curvature(sphere.vertices, sphere.faces)
    np.testing.assert_allclose(h, 1.0 / radius, rtol=1e-3)
    inverted = mean_curvature(sphere.vertices, sphere.faces[:, ::-1])  # normals inward: concave
    np.testing.assert_allclose(inverted, -1.0 / radius, rtol=1e-3)


def test_mean_curvature_boundary_vertices_take_interior_mean():
    sphere = trimesh.creation.icosphere(3)
    keep = sphere.vertices[sphere.faces].mean(axis=1)[:, 2] < 0.3  # open cap
    part = trimesh.Trimesh(sphere.vertices, sphere.faces[keep], process=False)
    part.remove_unreferenced_vertices()
    vertices, faces = np.asarray(part.vertices), np.asarray(part.faces)
    on_boundary = boundary_vertices(faces, len(vertices))
    assert on_boundary.sum() > 10
    h = mean_curvature(vertices, faces)
    raw = mean_curvature(vertices, faces, boundary="raw")
    assert np.all(np.isfinite(h))
    np.testing.assert_array_equal(h[~on_boundary], raw[~on_boundary])
    # every boundary vertex ends up near the sphere's curvature, unlike the raw operator
    np.testing.assert_allclose(h[on_boundary], 1.0, atol=0.1)
    assert np.abs(raw[on_boundary] - 1.0).max() > 1.0


def test_mean_curvature_of_plane_is_zero():
    grid = trimesh.creation.box().subdivide()  # use one flat side only
    faces = grid.faces[np.isclose(grid.vertices[grid.faces][:, :, 2], 0.5).all(axis=1)]
    h = mean_curvature(grid.vertices, faces)
    used = np.unique(faces)
    assert np.abs(h[used]).max() < 1e-9


# -- Gaussian-weighted averages (eq. 1) -----------------------------------------------------

@pytest.mark.parametrize("chunk_pairs, max_pair_bytes", [(7, 1 << 30), (1 << 20, 1 << 30), (1 << 20, 0)])
def test_gaussian_averages_match_dense_brute_force(chunk_pairs, max_pair_bytes, monkeypatch):
    """All pairs at once, in small chunks, and generated block by block (max_pair_bytes = 0,
    blocks of 37 points: the path big meshes take to bound memory)."""
    import methods.msg as msg

    monkeypatch.setattr(msg, "MAX_PAIR_BYTES", max_pair_bytes)
    monkeypatch.setattr(msg, "PAIR_BLOCK_POINTS", 37)
    mesh = noisy_ellipsoid(2)
    values = np.random.default_rng(3).standard_normal(mesh.n_vertices)
    sigmas = [0.05, 0.1, 0.2, 0.1, 0.4]  # a repeat, and radii from a few to all vertices
    got = gaussian_weighted_averages(mesh.vertices, values, sigmas, chunk_pairs=chunk_pairs)
    assert got.shape == (len(sigmas), mesh.n_vertices)
    for row, sigma in zip(got, sigmas, strict=True):
        expected = dense_gaussian_average(mesh.vertices, values, sigma)
        np.testing.assert_allclose(row, expected, rtol=1e-12, atol=1e-12)
    single = gaussian_weighted_average(mesh.vertices, values, 0.2, cutoff=3.0)
    np.testing.assert_allclose(single, dense_gaussian_average(mesh.vertices, values, 0.2, cutoff=3.0), rtol=1e-12)


def test_levels_match_dense_definition():
    mesh = noisy_ellipsoid(2)
    method = MeshSaliency()
    eps = method.eps_fraction * method.size(mesh)
    curvature = method.curvature(mesh)
    levels = method.levels(mesh)
    for level, factor in zip(levels, method.scale_factors, strict=True):
        fine = dense_gaussian_average(mesh.vertices, curvature, factor * eps)
        coarse = dense_gaussian_average(mesh.vertices, curvature, 2 * factor * eps)
        np.testing.assert_allclose(level, np.abs(fine - coarse), rtol=1e-10, atol=1e-10 * np.abs(curvature).max())


# -- suppression ------------------------------------------------------------------------------

def path_adjacency(n: int) -> sp.csr_matrix:
    rows = np.arange(n - 1)
    a = sp.coo_matrix((np.ones(n - 1), (rows, rows + 1)), shape=(n, n))
    return (a + a.T).tocsr()


def test_local_maxima_on_a_path():
    values = np.array([0.0, 2.0, 1.0, 1.0, 3.0, 3.0, 0.0, 0.0, 0.0, 0.5])
    expected = np.array([False, True, False, False, True, True, False, False, False, True])
    np.testing.assert_array_equal(local_maxima(values, path_adjacency(len(values))), expected)
    # ties up to the tolerance count as equal
    nudged = values + np.array([0, 0, 0, 1e-12, 0, 0, 0, 1e-12, 0, 0])
    np.testing.assert_array_equal(local_maxima(nudged, path_adjacency(len(values)), tolerance=1e-9), expected)


def test_suppression_factor_is_squared_gap_to_mean_local_maximum():
    level = np.array([0.0, 4.0, 0.0, 2.0, 0.0, 1.0, 0.0])  # maxima 4 (global), 2, 1
    out = suppress(level, path_adjacency(len(level)))
    normalised = level / 4.0
    np.testing.assert_allclose(out, normalised * (1.0 - (0.5 + 0.25) / 2) ** 2)
    np.testing.assert_array_equal(minmax_normalise(np.full(4, 2.0)), np.zeros(4))


# -- the method -------------------------------------------------------------------------------

def test_axis_aligned_box_is_not_rotation_invariant():
    """With the literal box eps turns with the mesh: the variant declares translation and scale
    only, they hold, and a rotation does move the map."""
    mesh = noisy_ellipsoid(3)
    method = MeshSaliency(diagonal="axis_aligned")
    assert method.invariances == ("translation", "scale")
    checks.check_declared_invariances(method, mesh)
    rotated = minmax_normalise(method.predict(checks.transformed(mesh, "rigid")))
    assert np.abs(rotated - minmax_normalise(method.predict(mesh))).max() > 1e-6


def test_an_unknown_option_value_is_refused_in_one_line():
    with pytest.raises(ValueError, match=r"^msg: diagonal must be one of \('principal', 'axis_aligned'\), got 'x'$"):
        MeshSaliency(diagonal="x")


def test_top_saliency_at_protrusions():
    mesh, _, angle = spiky_sphere()
    saliency = MeshSaliency().predict(mesh)
    top = np.argsort(-saliency)[: mesh.n_vertices // 100]  # top 1 %
    assert angle[top].max() < 0.35  # on a cusp (width 0.25 rad) or its first ring outside
    top2 = np.argsort(-saliency)[: mesh.n_vertices // 50]
    unit = mesh.vertices / np.linalg.norm(mesh.vertices, axis=1, keepdims=True)
    centres = unit[[0, 3, 5, 8, 10]]
    nearest_spike = np.argmax(unit[top2] @ centres.T, axis=1)
    assert set(nearest_spike.tolist()) == set(range(5))  # every cusp is found


def test_saliency_is_non_negative():
    mesh, _, _ = spiky_sphere(3)
    assert MeshSaliency().predict(mesh).min() >= 0


def test_flat_mesh_gives_zero_saliency():
    grid = trimesh.creation.box().subdivide().subdivide()
    faces = grid.faces[np.isclose(grid.vertices[grid.faces][:, :, 2], 0.5).all(axis=1)]
    part = trimesh.Trimesh(grid.vertices, faces, process=False)
    part.remove_unreferenced_vertices()
    out = MeshSaliency().predict(Mesh(part.vertices, part.faces))
    np.testing.assert_array_equal(out, 0.0)


def test_options_are_normalised_and_recorded_as_json_writes_them():
    method = MeshSaliency(scale_factors=[2, 4], cutoff=3)
    assert method.scale_factors == (2.0, 4.0) and isinstance(method.cutoff, float)
    assert method.config()["scale_factors"] == [2.0, 4.0] and method.config()["cutoff"] == 3.0
