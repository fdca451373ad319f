"""MeshCNN's edge mesh, features and pooling (methods.learning.meshcnn_mesh, meshcnn_pool): the
analytic angles of regular solids, the features' invariances, the neighbour convention, the
collapses keeping a closed 2-manifold, and the poor meshes it takes or refuses by name."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from geometry.mesh import Mesh
from geometry.topology import euler_characteristic
from methods.learning.meshcnn_mesh import MeshCNNInputError, edge_features, edge_topology
from methods.learning.meshcnn_pool import pool_edges
from tests.meshes import icosphere, noisy_ellipsoid, torus

ROTATION = Rotation.from_euler("xyz", [0.4, -0.9, 2.2]).as_matrix()


def regular(kind: str) -> Mesh:
    if kind == "tetrahedron":
        vertices = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float)
        faces = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
        return Mesh(vertices, faces, name=kind)
    if kind == "octahedron":
        vertices = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
        faces = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
        return Mesh(vertices, faces, name=kind)
    ico = trimesh.creation.icosahedron()
    return Mesh(ico.vertices, ico.faces, name=kind)


# interior dihedral angles of the regular solids, and the equilateral triangle's height / side
DIHEDRAL = {"tetrahedron": np.arccos(1 / 3), "octahedron": np.arccos(-1 / 3), "icosahedron": np.arccos(-np.sqrt(5) / 3)}
EQUILATERAL_RATIO = np.sqrt(3) / 2


@pytest.mark.parametrize("kind", sorted(DIHEDRAL))
def test_features_of_regular_solids_are_their_analytic_angles(kind):
    mesh = regular(kind)
    topology = edge_topology(mesh.faces)
    assert topology.n_edges == {"tetrahedron": 6, "octahedron": 12, "icosahedron": 30}[kind]
    features = edge_features(mesh.vertices, topology)
    np.testing.assert_allclose(features[:, 0], DIHEDRAL[kind], atol=1e-12)
    np.testing.assert_allclose(features[:, 1:3], np.pi / 3, atol=1e-12)
    np.testing.assert_allclose(features[:, 3:5], EQUILATERAL_RATIO, atol=1e-12)


def test_a_flat_pair_has_dihedral_pi_and_a_fold_less():
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]])
    faces = np.array([[0, 1, 2], [2, 1, 3]])
    topology = edge_topology(faces)
    shared = [i for i, (a, b) in enumerate(topology.edges) if (a, b) == (1, 2)][0]
    assert edge_features(vertices, topology)[shared, 0] == pytest.approx(np.pi)
    folded = vertices.copy()
    folded[3, 2] = 1.0  # lift the far corner: the pair folds
    assert edge_features(folded, topology)[shared, 0] < np.pi - 0.3
    # a right isosceles triangle on the diagonal: inner angle pi/2, height / side 1/2
    assert edge_features(vertices, topology)[shared, 1:] == pytest.approx([np.pi / 2, np.pi / 2, 0.5, 0.5])


def test_features_are_invariant_to_rigid_motion_scaling_and_orientation():
    mesh = noisy_ellipsoid(2, seed=3)
    topology = edge_topology(mesh.faces)
    features = edge_features(mesh.vertices, topology)
    moved = 2.7 * mesh.vertices @ ROTATION.T + np.array([3.0, -1.0, 0.5])
    np.testing.assert_allclose(edge_features(moved, topology), features, atol=1e-10)
    reversed_faces = edge_topology(mesh.faces[:, ::-1])  # every edge read the other way
    np.testing.assert_array_equal(reversed_faces.edges, topology.edges)
    np.testing.assert_allclose(edge_features(mesh.vertices, reversed_faces), features, atol=1e-12)
    swapped = edge_topology(mesh.faces[::-1])  # every edge's sides swapped
    np.testing.assert_allclose(edge_features(mesh.vertices, swapped), features, atol=1e-12)
    assert len(np.unique(features[:, 0].round(6))) > 100  # the mesh is generic: the check can fail


def test_neighbours_follow_the_papers_convention():
    """a, b from side 0 and c, d from side 1; a and c touch opposite endpoints (section 3.1): the
    two orderings (a, b, c, d) and (c, d, a, b) pair {a, c} and {b, d} whichever side is first."""
    mesh = noisy_ellipsoid(2, seed=3)
    topology, swapped = edge_topology(mesh.faces), edge_topology(mesh.faces[::-1])
    edges = topology.edges
    for e in range(0, topology.n_edges, 7):
        u, v = topology.direction[e]
        a, b, c, d = (set(edges[k]) for k in topology.gemm[e])
        w0, w1 = topology.apex[e]
        assert a == {v, w0} and b == {w0, u} and c == {u, w1} and d == {w1, v}
        pairs = {frozenset(topology.gemm[e][[0, 2]]), frozenset(topology.gemm[e][[1, 3]])}
        assert pairs == {frozenset(swapped.gemm[e][[0, 2]]), frozenset(swapped.gemm[e][[1, 3]])}
        assert frozenset(topology.gemm[e][[0, 2]]) == frozenset(swapped.gemm[e][[0, 2]])


def closed_manifold(topology, n_vertices: int) -> tuple[bool, int]:
    """(every edge in two faces, each face once, no face repeated on the same vertices, valence
    >= 3; Euler characteristic of the faces)."""
    sides = topology.sides
    faces_sets = {frozenset(f) for f in topology.faces.tolist()}
    valence = np.bincount(topology.edges.ravel(), minlength=n_vertices)
    used = np.unique(topology.faces)
    ok = (bool(np.all(sides >= 0)) and np.array_equal(np.bincount(sides.ravel(), minlength=len(topology.faces)),
                                                        np.full(len(topology.faces), 3))
          and len(faces_sets) == len(topology.faces) and bool(np.all(valence[used] >= 3))
          and 2 * topology.n_edges == 3 * len(topology.faces))
    return ok, len(used) - topology.n_edges + len(topology.faces)


@pytest.mark.parametrize("mesh, chi", [(icosphere(3), 2), (torus(sections=24, rings=12), 0)])
def test_pooling_keeps_a_closed_manifold_and_reaches_its_target(mesh, chi):
    topology = edge_topology(mesh.faces)
    assert closed_manifold(topology, mesh.n_vertices) == (True, chi)
    rng = np.random.default_rng(0)
    levels = [topology]
    for target in (int(0.79 * topology.n_edges), int(0.59 * topology.n_edges), int(0.26 * topology.n_edges)):
        result = pool_edges(levels[-1], rng.random(levels[-1].n_edges), target)
        pooled = result.topology
        assert target - 3 < pooled.n_edges <= target
        assert closed_manifold(pooled, mesh.n_vertices) == (True, chi)
        assert euler_characteristic(pooled.faces, mesh.n_vertices) == chi
        # every input edge is in a group, every pooled edge has one
        assert set(result.group_cols.tolist()) == set(range(levels[-1].n_edges))
        assert set(result.group_rows.tolist()) == set(range(pooled.n_edges))
        levels.append(pooled)


def test_pooling_collapses_the_smallest_edges_first():
    mesh = icosphere(2)
    topology = edge_topology(mesh.faces)
    priority = np.random.default_rng(1).random(topology.n_edges)
    result = pool_edges(topology, priority, topology.n_edges - 3)  # one collapse
    grouped = np.bincount(result.group_rows, minlength=result.topology.n_edges)
    merged = set(result.group_cols[np.isin(result.group_rows, np.flatnonzero(grouped > 1))].tolist())
    assert int(np.argmin(priority)) in merged and len(merged) == 5  # e and the four side edges


def test_pooling_leaves_boundaries_alone_and_stops_when_nothing_is_left():
    mesh = icosphere(2)
    open_faces = mesh.faces[5:]  # a hole
    topology = edge_topology(open_faces)
    assert topology.boundary.sum() > 0
    result = pool_edges(topology, np.random.default_rng(2).random(topology.n_edges), 10)
    pooled = result.topology
    assert pooled.n_edges > 10  # the boundary ring and its neighbours cannot go
    assert np.all(np.bincount(pooled.sides[pooled.sides >= 0], minlength=len(pooled.faces)) == 3)
    boundary_before = {tuple(e) for e in topology.edges[topology.boundary].tolist()}
    boundary_after = {tuple(e) for e in pooled.edges[pooled.boundary].tolist()}
    assert boundary_after == boundary_before


def test_a_non_manifold_edge_keeps_two_faces_and_the_third_becomes_a_boundary():
    mesh = icosphere(1)
    a, b = mesh.edges[0]
    fin = np.vstack([mesh.vertices, [[3.0, 3.0, 3.0]]])
    faces = np.vstack([mesh.faces, [[a, b, len(mesh.vertices)]]])
    topology = edge_topology(faces)
    assert topology.dropped_faces == 1 and len(topology.faces) == mesh.n_faces
    assert np.all(topology.sides >= 0)
    assert np.isfinite(edge_features(fin, topology)).all()


def test_an_empty_mesh_is_refused_by_name():
    from methods.learning.config import resolve_config
    from methods.learning.meshcnn_data import prepare_meshcnn

    empty = Mesh(np.zeros((3, 3)), np.zeros((0, 3), np.int64), name="nothing")
    with pytest.raises(MeshCNNInputError, match="'nothing' has no faces"):
        prepare_meshcnn(resolve_config("meshcnn", "bce", "tiny"), empty)
