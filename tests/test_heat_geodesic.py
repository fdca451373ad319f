"""The batched heat method (`geometry.heat_geodesic`): analytic distances, agreement with
potpourri3d's one-source solver, the far field of long meshes, and which meshes it takes."""
from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh

from geometry.geodesic import GeodesicSolver
from geometry.heat_geodesic import (
    BatchedHeatSolver,
    cotan_weights,
    intrinsic_delaunay,
    mollified_lengths,
    supports_mesh,
)
from geometry.io import load_mesh
from geometry.mesh import Mesh
from geometry.topology import connected_components
from shapes.poor_meshes import anisotropic_cad, needle_scan, uv_capsule
from tests.meshes import icosphere, noisy_ellipsoid, torus


def tube(around: int = 8, along: int = 3000, radius: float = 1.0) -> Mesh:
    """An open cylinder of `along` rings of `around` vertices along z, ring spacing = the chord
    between neighbours on a ring (near-isoceles triangles, `along` edges long). Vertex ids
    start at the middle ring, so that nothing depends on the source being vertex 0."""
    step = 2 * radius * np.sin(np.pi / around)
    angle = 2 * np.pi * np.arange(around) / around
    ring = np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)
    vertices = np.concatenate([np.column_stack([ring, np.full(around, k * step)]) for k in range(along)])
    a = np.arange(around)
    b = (a + 1) % around
    faces = []
    for k in range(along - 1):
        lo, hi = k * around, (k + 1) * around
        faces += [np.column_stack([lo + a, lo + b, hi + b]), np.column_stack([lo + a, hi + b, hi + a])]
    shift = (along // 2) * around
    return Mesh(np.roll(vertices, -shift, axis=0), (np.concatenate(faces) - shift) % len(vertices), name="tube")


def _pp3d(mesh: Mesh, sources) -> np.ndarray:
    import potpourri3d as pp3d

    solver = pp3d.MeshHeatMethodDistanceSolver(np.ascontiguousarray(mesh.vertices), np.ascontiguousarray(mesh.faces),
                                               t_coef=1.0, use_robust=True)
    return np.stack([solver.compute_distance(int(s)) for s in sources])


def test_cotan_weights_and_areas_of_a_right_triangle():
    # legs 3 and 4 along x and y: corner 0 at the right angle (cot 0), corner 1 opposite the
    # 4-edge (cot 3/4), corner 2 opposite the 3-edge (cot 4/3)
    lengths = np.array([[5.0, 4.0, 3.0]])
    weights, area = cotan_weights(lengths)
    np.testing.assert_allclose(area, [6.0])
    np.testing.assert_allclose(weights, [0.0, 0.5 * 3 / 4, 0.5 * 4 / 3], atol=1e-15)


def test_mollification_adds_the_smallest_offset_that_makes_every_triangle_valid():
    lengths = np.array([[2.0, 1.0, 1.0], [1.0, 1.0, 1.0]])  # the first is flat
    mollified, eps = mollified_lengths(lengths, mean_edge=1.0, factor=1e-5)
    assert eps == pytest.approx(1e-5)
    a, b, c = mollified[0]
    assert b + c - a == pytest.approx(1e-5)
    _, none = mollified_lengths(np.array([[1.0, 1.0, 1.0]]), mean_edge=1.0)
    assert none == 0.0


def test_intrinsic_delaunay_makes_every_edge_weight_nonnegative():
    mesh = needle_scan(subdivisions=3).mesh  # needles: angles near 180 degrees
    original = intrinsic_delaunay(mesh.vertices, mesh.faces, robust=False)
    flipped = intrinsic_delaunay(mesh.vertices, mesh.faces)
    for triangulation, expect_negative in ((original, True), (flipped, False)):
        weights, _ = cotan_weights(triangulation.lengths)
        tails = triangulation.faces[:, [1, 2, 0]].ravel()
        tips = triangulation.faces[:, [2, 0, 1]].ravel()
        n = mesh.n_vertices
        keys = np.minimum(tails, tips) * n + np.maximum(tails, tips)
        _, inverse = np.unique(keys, return_inverse=True)
        per_edge = np.bincount(inverse, weights=weights)
        assert (per_edge.min() < -1e-9) == expect_negative
    # the total area is kept
    assert cotan_weights(flipped.lengths)[1].sum() == pytest.approx(mesh.area, rel=1e-9)


@pytest.mark.parametrize("subdivisions, tol", [(4, 0.02), (5, 0.01)])
def test_sphere_distances_match_great_circles(subdivisions, tol):
    mesh = icosphere(subdivisions)
    unit = mesh.vertices / np.linalg.norm(mesh.vertices, axis=1, keepdims=True)
    sources = np.array([0, 100, 2000])
    got = BatchedHeatSolver(mesh.vertices, mesh.faces).distances(sources)
    exact = np.arccos(np.clip(unit[sources] @ unit.T, -1, 1))
    assert np.abs(got - exact).max() < tol * np.pi
    np.testing.assert_array_equal(got[np.arange(3), sources], 0.0)


def test_a_block_of_sources_equals_the_sources_one_at_a_time_bit_for_bit():
    """Whatever block a field is solved in, it has the bits of the field solved alone, so no
    result depends on which fields a run asked for together (CHOLMOD's four-column kernel
    rounds otherwise: `_SOLVE_COLUMNS`)."""
    mesh = torus()
    solver = BatchedHeatSolver(mesh.vertices, mesh.faces)
    sources = np.array([3, 500, 77, 3, 1000, 12, 640, 901, 250])
    single = np.stack([solver.distances([s])[0] for s in sources])
    for width in (2, 4, 5, 9):
        np.testing.assert_array_equal(solver.distances(sources[:width]), single[:width])
    np.testing.assert_array_equal(solver.distances(sources[::-1])[::-1], single)


def test_distances_scale_with_the_mesh_and_do_not_depend_on_its_units():
    # a power-of-two factor scales every length exactly: the same flips, the same fields
    mesh = torus()
    sources = np.array([0, 321])
    base = BatchedHeatSolver(mesh.vertices, mesh.faces).distances(sources)
    for factor in (2.0 ** -20, 2.0 ** 20):
        scaled = BatchedHeatSolver(mesh.vertices * factor, mesh.faces).distances(sources)
        np.testing.assert_allclose(scaled / factor, base, rtol=1e-12, atol=1e-12)
    # any other factor rounds the lengths, which can break a cocircular tie the other way (the
    # torus grid is full of them), so this checks a mesh without ties
    noisy = noisy_ellipsoid()
    base = BatchedHeatSolver(noisy.vertices, noisy.faces).distances(sources)
    for factor in (1e-6, 3.7, 1e6):
        scaled = BatchedHeatSolver(noisy.vertices * factor, noisy.faces).distances(sources)
        np.testing.assert_allclose(scaled / factor, base, rtol=1e-7, atol=1e-9 * base.max())


@pytest.mark.parametrize("make, tol", [
    (lambda: icosphere(4), 1e-3),
    (lambda: anisotropic_cad().mesh, 5e-4),
    (lambda: needle_scan(subdivisions=4).mesh, 2e-3),
    # grids of cocircular cells (isosceles trapezoids), where the Delaunay diagonals, and so
    # the per-face gradients but not the operators, are a tie-break (module docstring):
    # measured 6.0e-3 and 1.2e-2
    (torus, 1e-2),
    (lambda: uv_capsule(32).mesh, 2e-2),
], ids=["icosphere", "anisotropic-cad", "needle-scan", "torus", "uv-capsule"])
def test_fields_agree_with_potpourri3d(make, tol):
    mesh = make()
    sources = np.random.default_rng(0).choice(mesh.n_vertices, 12, replace=False)
    got = BatchedHeatSolver(mesh.vertices, mesh.faces).distances(sources)
    assert np.abs(got - _pp3d(mesh, sources)).max() < tol * np.sqrt(mesh.area)


def test_fields_agree_with_potpourri3d_on_the_shared_real_meshes(shared_meshes):
    # closed meshes within 4e-3 sqrt(area) (measured up to 2.8e-3: fandisk's flat CAD patches
    # are cocircular); meshes with a boundary within 1e-2 (measured 6.7e-3: potpourri3d's
    # tufted cover also flips boundary edges, libigl keeps them)
    checked = 0
    for path in sorted(shared_meshes.glob("*.obj")):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the loader reports its repairs
            mesh = load_mesh(path)
        if not supports_mesh(mesh.faces):
            continue
        sources = np.random.default_rng(0).choice(mesh.n_vertices, 8, replace=False)
        got = BatchedHeatSolver(mesh.vertices, mesh.faces).distances(sources)
        closed = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).is_watertight
        tol = 4e-3 if closed else 1e-2
        labels = connected_components(mesh.faces, mesh.n_vertices)
        same = labels[None, :] == labels[sources][:, None]  # other components: no distance
        assert np.abs(got - _pp3d(mesh, sources))[same].max() < tol * np.sqrt(mesh.area), path.name
        checked += 1
    assert checked >= 5


def _end_generator(mesh: Mesh) -> np.ndarray:
    """Vertex ids of the generator through the first vertex of the bottom ring, bottom first."""
    bottom = np.flatnonzero(mesh.vertices[:, 2] == 0)
    first = bottom[np.argmax(mesh.vertices[bottom, 0])]
    same = np.flatnonzero(np.isclose(mesh.vertices[:, 0], mesh.vertices[first, 0])
                          & np.isclose(mesh.vertices[:, 1], mesh.vertices[first, 1]))
    return same[np.argsort(mesh.vertices[same, 2])]


def test_the_far_field_of_a_long_tube_does_not_underflow():
    # 3,000 rings, from one end: at t = h^2 a unit heat source underflows to exactly 0 about 700
    # rings away, and still would at the t the extent gives (about 1,500 rings); the scaled
    # source and the raised t keep the whole field
    mesh = tube()
    solver = BatchedHeatSolver(mesh.vertices, mesh.faces)
    line = _end_generator(mesh)
    got = solver.distances([line[0]])[0]
    along = mesh.vertices[:, 2]
    assert solver.t_coef_used > 1.0
    # on a developable tube the geodesic along a generator is the straight line
    assert np.abs(got[line] - along[line]).max() < 0.01 * along.max()
    euclid = np.linalg.norm(mesh.vertices - mesh.vertices[line[0]], axis=1)
    assert (got - euclid).min() > -0.01 * along.max()


def test_the_far_field_underflows_without_the_scaled_source(monkeypatch):
    import geometry.heat_geodesic as heat_geodesic

    monkeypatch.setattr(heat_geodesic, "HEAT_PEAK", 1.0)
    monkeypatch.setattr(heat_geodesic, "HEAT_DECAY_RANGE", np.inf)  # t stays h^2
    mesh = tube()
    line = _end_generator(mesh)
    got = heat_geodesic.BatchedHeatSolver(mesh.vertices, mesh.faces).distances([line[0]])[0]
    along = mesh.vertices[:, 2]
    assert np.abs(got[line] - along[line]).max() > 0.1 * along.max()


def test_which_meshes_the_batched_solver_takes():
    sphere = icosphere(2)
    assert supports_mesh(sphere.faces)
    assert supports_mesh(sphere.faces[1:])  # a boundary
    flipped = sphere.faces.copy()
    flipped[0] = flipped[0, ::-1]
    assert not supports_mesh(flipped)  # inconsistently oriented
    fin = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    assert not supports_mesh(fin)  # three faces on one edge
    assert not supports_mesh(np.array([[0, 1, 1], [0, 1, 2]]))
    with pytest.raises(ValueError, match="edge-manifold"):
        BatchedHeatSolver(np.eye(3, 3).repeat(2, axis=0)[:5], fin)


def test_the_geodesic_solver_records_which_heat_solver_ran():
    sphere = icosphere(2)
    assert GeodesicSolver(sphere).params["heat_solver"] == "batched"
    flipped = sphere.faces.copy()
    flipped[0] = flipped[0, ::-1]
    mixed = Mesh(sphere.vertices, flipped)
    solver = GeodesicSolver(mixed)
    assert solver.params["heat_solver"] == "potpourri3d"
    np.testing.assert_allclose(solver.from_source(0), GeodesicSolver(sphere).from_source(0), atol=2e-3)


def test_a_vertex_on_no_face_gets_a_finite_solve():
    sphere = icosphere(2)
    vertices = np.vstack([sphere.vertices, [[5.0, 0, 0]]])
    solver = BatchedHeatSolver(vertices, sphere.faces)
    got = solver.distances([0])[0]
    assert np.isfinite(got).all()
    np.testing.assert_allclose(got[:-1], BatchedHeatSolver(sphere.vertices, sphere.faces).distances([0])[0],
                               atol=1e-9)
