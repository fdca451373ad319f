"""Analytic truths of the geometry layer."""
from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh

from geometry.affinity import AffinityParams, knn_gaussian_affinity
from geometry.curvature import face_features, gauss_diff
from geometry.geodesic import GeodesicFallbackWarning, GeodesicSolver
from geometry.mesh import Mesh
from geometry.topology import euler_characteristic, face_adjacency, nine_face_patch
from tests.meshes import double_torus, icosphere, torus


@pytest.mark.parametrize("make, chi", [(lambda: icosphere(3), 2), (torus, 0), (double_torus, -2)])
def test_gauss_bonnet(make, chi):
    mesh = make()
    assert euler_characteristic(mesh.faces, mesh.n_vertices) == chi
    assert mesh.vertex_gaussian_curvature.sum() == pytest.approx(2 * np.pi * chi, abs=1e-8)


def test_mesh_is_immutable_and_typed(sphere_mesh):
    assert sphere_mesh.vertices.dtype == np.float64 and sphere_mesh.faces.dtype == np.int64
    with pytest.raises(ValueError):
        sphere_mesh.vertices[0, 0] = 1.0
    with pytest.raises(AttributeError):
        sphere_mesh.name = "other"  # type: ignore[misc]


def test_face_adjacency_is_symmetric_on_closed_mesh(sphere_mesh):
    adj = face_adjacency(sphere_mesh.faces)
    assert (adj >= 0).all()
    for f in range(0, sphere_mesh.n_faces, 37):
        for g in adj[f]:
            assert f in adj[g]
            assert len(set(sphere_mesh.faces[f]) & set(sphere_mesh.faces[g])) == 2


def test_nine_face_patch_on_closed_mesh(sphere_mesh):
    patch = nine_face_patch(face_adjacency(sphere_mesh.faces))
    assert patch.shape == (sphere_mesh.n_faces, 9)
    assert (patch >= 0).all()
    for f in range(0, sphere_mesh.n_faces, 53):
        assert len(set(patch[f])) == 9 and f not in patch[f]
        ring1 = set(patch[f, :3])
        for g in patch[f, 3:]:  # every 2-ring face is edge-adjacent to a 1-ring face
            assert ring1 & set(face_adjacency(sphere_mesh.faces)[g])


def test_nine_face_patch_marks_boundary():
    # Two triangles sharing one edge: each has 1 neighbour and no 2-ring.
    faces = np.array([[0, 1, 2], [2, 1, 3]])
    patch = nine_face_patch(face_adjacency(faces))
    assert sorted(patch[0][patch[0] >= 0].tolist()) == [1]
    assert sorted(patch[1][patch[1] >= 0].tolist()) == [0]


def test_gauss_diff_by_hand():
    g_face = np.array([1.0, 3.0, 5.0])
    patch = np.full((3, 9), -1)
    patch[0, :2] = [1, 2]  # mean 4 -> |1 - 4| = 3
    patch[1, :1] = [0]  # mean 1 -> 2
    assert gauss_diff(g_face, patch).tolist() == [3.0, 2.0, 0.0]


def test_face_features_shape(sphere_mesh):
    feats = face_features(sphere_mesh.vertices, sphere_mesh.faces, sphere_mesh.face_adjacency)
    assert feats.shape == (sphere_mesh.n_faces, 2) and np.isfinite(feats).all()
    # Each vertex's deficit is shared by its incident faces, a third each.
    valence = np.bincount(sphere_mesh.faces.reshape(-1), minlength=sphere_mesh.n_vertices)
    expected = (sphere_mesh.vertex_gaussian_curvature * valence).sum() / 3.0
    assert feats[:, 0].sum() == pytest.approx(expected, rel=1e-12)


def test_knn_gaussian_affinity_matches_formula():
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 2, 0], [3, 0, 0]], dtype=float)
    params = AffinityParams(k=3, sigma=1.5, eps=0.0, delta=1e-8)
    neighbours, weights, sigma = knn_gaussian_affinity(points, params)
    assert sigma == 1.5
    assert neighbours[0].tolist() == [0, 1, 2] and weights[0, 0] == 1.0
    raw = np.exp(-np.array([1.0, 4.0]) / 1.5 ** 2)
    np.testing.assert_allclose(weights[0, 1:], raw / (raw.sum() + 1e-8), rtol=1e-12)


def test_face_to_vertex_mean(sphere_mesh):
    values = np.arange(sphere_mesh.n_faces, dtype=float)
    out = sphere_mesh.faces_to_vertices(values)
    v = 17
    ring = np.nonzero((sphere_mesh.faces == v).any(axis=1))[0]
    assert out[v] == pytest.approx(values[ring].mean())


@pytest.mark.parametrize("backend, tol", [("heat", 0.02), ("exact", 0.01)])
def test_sphere_geodesics_match_great_circles(backend, tol):
    mesh = icosphere(4)
    unit = mesh.vertices / np.linalg.norm(mesh.vertices, axis=1, keepdims=True)
    solver = GeodesicSolver(mesh, backend=backend)
    for source in (0, 100, 2000):
        exact = np.arccos(np.clip(unit @ unit[source], -1, 1))
        # Error relative to the largest distance (pi): heat 2%, exact polyhedral 1% (the
        # polyhedron is slightly shorter than the sphere).
        assert np.abs(solver.from_source(source) - exact).max() < tol * np.pi


def test_heat_guard_falls_back_to_steiner_on_sliver_capsule():
    capsule = trimesh.creation.capsule(height=2.0, radius=0.5, count=[32, 32])
    mesh = Mesh(capsule.vertices, capsule.faces, name="capsule")
    unguarded = GeodesicSolver(mesh, guard=False)
    exact = GeodesicSolver(mesh, backend="exact")
    source = 146
    euclid = np.linalg.norm(mesh.vertices - mesh.vertices[source], axis=1)
    # The failure being guarded against: heat distances far below the straight line.
    assert (euclid - unguarded.from_source(source)).max() > 0.3
    assert (euclid - exact.from_source(source)).max() <= 1e-9
    with pytest.warns(GeodesicFallbackWarning):
        guarded = GeodesicSolver(mesh)
    assert guarded.backend_used == "steiner"
    # upper bounds of the exact distances, within 1% of sqrt(area) where the protocol reads them
    # (below 0.25 sqrt(area); measured 0.5%) and 2% everywhere (measured 1.2%)
    exact_distances = exact.from_source(source)
    error = (guarded.from_source(source) - exact_distances) / np.sqrt(mesh.area)
    near = exact_distances < 0.25 * np.sqrt(mesh.area)
    assert error.min() >= -1e-9 and error[near].max() < 0.01 and error.max() < 0.02


def test_heat_guard_checks_every_component():
    sphere = trimesh.creation.icosphere(2)
    capsule = trimesh.creation.capsule(height=2.0, radius=0.5, count=[32, 32]).apply_translation([10.0, 0, 0])
    both = trimesh.util.concatenate([sphere, capsule])  # the sphere holds the min-x vertex
    mesh = Mesh(both.vertices, both.faces, name="sphere+capsule")
    with pytest.warns(GeodesicFallbackWarning):
        solver = GeodesicSolver(mesh)
    assert solver.backend_used == "steiner"
    assert GeodesicSolver(Mesh(sphere.vertices, sphere.faces)).backend_used == "heat"


def test_unreachable_component_is_infinite():
    a = trimesh.creation.icosphere(2)
    b = trimesh.creation.icosphere(2)
    b.apply_translation([5, 0, 0])
    both = trimesh.util.concatenate([a, b])
    mesh = Mesh(both.vertices, both.faces)
    with warnings.catch_warnings():
        warnings.simplefilter("error", GeodesicFallbackWarning)  # both spheres keep the heat method
        solver = GeodesicSolver(mesh)
        dist = solver.from_source(0)
    assert solver.backend_used == "heat"
    assert np.isinf(dist[len(a.vertices):]).all() and np.isfinite(dist[:len(a.vertices)]).all()


def test_truncated_exact_geodesics_are_exact_below_the_radius():
    mesh = icosphere(3)
    full = GeodesicSolver(mesh, backend="exact")
    truncated = GeodesicSolver(mesh, backend="exact", exact_radius=0.6)
    for source in (0, 77, 500):
        a, b = full.from_source(source), truncated.from_source(source)
        inside = a < 0.6
        np.testing.assert_allclose(b[inside], a[inside], atol=1e-9)
        assert (b[~inside] >= 0.6 - 1e-9).all()
        assert np.isinf(b).sum() > 0  # it really is truncated


def test_truncated_exact_geodesics_keep_the_faces_a_path_below_the_radius_crosses():
    """On a flat grid geodesics are straight: the path to a vertex just inside the radius
    crosses triangles with a corner outside it, which the truncated patch must keep."""
    n, h = 21, 0.1
    xs, ys = np.meshgrid(np.arange(n) * h, np.arange(n) * h * 0.87, indexing="ij")
    vertices = np.stack([xs.ravel() + 0.5 * h * (np.arange(n * n) % 2 == 0) * 0.3, ys.ravel(), 0 * xs.ravel()], 1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    mesh = Mesh(vertices, faces)
    source = int(idx[n // 2, n // 2])
    full = GeodesicSolver(mesh, backend="exact").from_source(source)
    for target in idx[n // 2 + 4, n // 2 - 4:n // 2 + 5]:  # a row of vertices at oblique angles
        radius = float(full[target]) + 1e-6  # the target just inside the radius
        truncated = GeodesicSolver(mesh, backend="exact", exact_radius=radius).from_source(source)
        inside = full < radius
        np.testing.assert_allclose(truncated[inside], full[inside], atol=1e-9, err_msg=f"radius {radius}")


def hairpin(n_long: int = 40, h: float = 0.1, gap: float = 0.3) -> tuple[Mesh, int, int]:
    """Two flat arms of 2 x n_long squares (side h), joined only at their far end: the arms'
    near tips are 2 h + gap apart in space and about 2 n_long h apart on the surface.
    Returns (mesh, the tip vertex of one arm, the tip vertex of the other)."""
    xs = np.arange(n_long + 1) * h
    ys = np.r_[0.0, h, 2 * h, 2 * h + gap / 2, 2 * h + gap, 3 * h + gap, 4 * h + gap]
    grid_x, grid_y = np.meshgrid(xs, ys, indexing="ij")
    vertices = np.stack([grid_x.ravel(), grid_y.ravel(), 0 * grid_x.ravel()], 1)
    idx = np.arange(len(vertices)).reshape(len(xs), len(ys))
    faces = []
    for i in range(len(xs) - 1):
        for j in range(len(ys) - 1):
            if j in (2, 3) and i < len(xs) - 3:  # the slot between the arms
                continue
            a, b, c, d = idx[i, j], idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1]
            faces += [(a, b, c), (a, c, d)]
    used = np.unique(faces)
    remap = np.full(len(vertices), -1)
    remap[used] = np.arange(len(used))
    return Mesh(vertices[used], remap[np.array(faces)]), int(remap[idx[0, 0]]), int(remap[idx[0, -1]])


def test_truncated_exact_geodesics_report_vertices_cut_off_in_the_patch_as_unreached():
    """By construction: the truncation ball around one arm's tip holds the other arm's tip,
    whose path leaves the ball; libigl reports such vertices as 0, the solver as inf."""
    mesh, tip, other = hairpin()
    assert GeodesicSolver(mesh, backend="exact").from_source(tip)[other] > 7.0
    truncated = GeodesicSolver(mesh, backend="exact", exact_radius=0.8).from_source(tip)
    assert np.isinf(truncated[other])
    assert np.count_nonzero(truncated == 0.0) == 1  # the source alone


def test_truncated_exact_geodesics_never_report_unreached_vertices_as_zero():
    from shapes.poor_meshes import anisotropic_cad

    mesh = anisotropic_cad().mesh  # source 1533: two vertices of its patch are cut off from it
    radius = 0.25 * np.sqrt(mesh.area)
    full = GeodesicSolver(mesh, backend="exact").from_source(1533)
    truncated = GeodesicSolver(mesh, backend="exact", exact_radius=radius).from_source(1533)
    finite = np.isfinite(truncated)
    assert (truncated[finite] >= full[finite] - 1e-9).all()
    inside = full < radius
    np.testing.assert_allclose(truncated[inside], full[inside], atol=1e-9)


@pytest.mark.parametrize("radius", [None, 0.5])
def test_steiner_geodesics_bound_exact_from_above_and_converge(radius):
    mesh = icosphere(3)
    exact = GeodesicSolver(mesh, backend="exact")
    steiner = GeodesicSolver(mesh, backend="steiner", exact_radius=radius)
    for source in (0, 77, 500):
        a, b = exact.from_source(source), steiner.from_source(source)
        inside = b < (np.inf if radius is None else radius)
        assert (b[inside] >= a[inside] - 1e-9).all()
        assert (b[inside] - a[inside]).max() < 0.01 * np.sqrt(mesh.area)
        if radius is not None:
            assert (a[~inside] >= radius - 0.01).all() and np.isinf(b).sum() > 0


def test_steiner_batches_equal_single_solves_and_radius_requests_are_honoured():
    mesh = icosphere(3)
    solver = GeodesicSolver(mesh, backend="steiner")
    batch = solver.from_sources([3, 40, 3, 200])
    fresh = GeodesicSolver(mesh, backend="steiner")
    np.testing.assert_array_equal(batch, np.stack([fresh.from_source(s) for s in (3, 40, 3, 200)]))
    near = GeodesicSolver(mesh, backend="steiner")
    short = near.from_source(7, radius=0.3)
    assert np.isinf(short).any() and np.isfinite(near.from_source(7, radius=None)).all()  # a wider request recomputes
    np.testing.assert_array_equal(near.from_source(7, radius=0.3), fresh.from_source(7))  # the wider field serves


def test_boundary_rule_takes_pi_minus_the_angle_sum_on_the_rim():
    """A flat square sheet: interior vertices have deficit 0; a straight rim vertex has angle
    sum pi (deficit pi under the paper's rule, 0 as geodesic curvature); a corner has angle sum
    pi/2 (deficit 3pi/2, turning pi/2). Gauss-Bonnet with boundary: the sum is 2*pi*chi = 2*pi."""
    from geometry.curvature import angle_deficit, boundary_vertex_mask

    n = 4
    xs, ys = np.meshgrid(np.arange(n + 1.0), np.arange(n + 1.0), indexing="ij")
    vertices = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    faces = np.concatenate([np.stack([idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()], 1),
                            np.stack([idx[:-1, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()], 1)])
    rim = boundary_vertex_mask(faces, len(vertices))
    assert rim.sum() == 4 * n and not rim[idx[1:-1, 1:-1].ravel()].any()
    corners = idx[[0, 0, n, n], [0, n, 0, n]]
    edge = np.setdiff1d(np.flatnonzero(rim), corners)
    paper, turning = angle_deficit(vertices, faces), angle_deficit(vertices, faces, boundary="geodesic")
    np.testing.assert_allclose(paper[~rim], 0, atol=1e-12)
    np.testing.assert_allclose(paper[edge], np.pi, atol=1e-12)
    np.testing.assert_allclose(paper[corners], 1.5 * np.pi, atol=1e-12)
    np.testing.assert_allclose(turning[edge], 0, atol=1e-12)
    np.testing.assert_allclose(turning[corners], 0.5 * np.pi, atol=1e-12)
    assert turning.sum() == pytest.approx(2 * np.pi, abs=1e-9)
    sphere = icosphere(2)
    np.testing.assert_array_equal(angle_deficit(sphere.vertices, sphere.faces, boundary="geodesic"),
                                  angle_deficit(sphere.vertices, sphere.faces))  # no rim: the rules agree
    with pytest.raises(ValueError, match="boundary rule"):
        angle_deficit(vertices, faces, boundary="rim")

