"""Perturbations of the robustness axis: sizes, surfaces, GT transfer, determinism, invariance."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from bench.mesh_evaluator import EvalParams, MeshEvaluator
from geometry import perturb as ops
from geometry.mesh import Mesh
from methods.curvature_saliency import CurvatureSaliency
from shapes.perturb import (
    KINDS,
    Perturbation,
    PerturbationError,
    parse_perturbations,
    perturb_mesh,
    perturb_sample,
    transfer_points,
)
from shapes.sample import Sample
from tests.meshes import noisy_ellipsoid


@pytest.fixture(scope="module")
def ellipsoid() -> Sample:
    mesh = noisy_ellipsoid(3)  # 642 vertices, 1,280 faces, closed
    return Sample(mesh_id="ellipsoid", category="test", mesh=mesh, gt_points=[0, 100, 321, 500])


def surface_gap(source: Mesh, target: Mesh, n: int = 3000) -> float:
    """One-sided Hausdorff distance (max over n surface samples of `source`) to `target`."""
    import igl

    points, _ = trimesh.sample.sample_surface(trimesh.Trimesh(source.vertices, source.faces, process=False), n,
                                              seed=0)
    return float(np.sqrt(igl.point_mesh_squared_distance(points, target.vertices, target.faces)[0]).max())


def is_closed_manifold(mesh: Mesh) -> bool:
    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    return bool(tm.is_watertight and tm.is_winding_consistent)


def test_noise_level_zero_is_the_identity_and_noise_keeps_connectivity(ellipsoid):
    for kind in ("noise", "noise3d"):
        same = perturb_mesh(ellipsoid.mesh, Perturbation(kind, 0.0))
        assert same.mesh is ellipsoid.mesh
        moved = perturb_mesh(ellipsoid.mesh, Perturbation(kind, 0.3)).mesh
        assert np.array_equal(moved.faces, ellipsoid.mesh.faces)
        step = np.linalg.norm(moved.vertices - ellipsoid.mesh.vertices, axis=1)
        edge = ops.mean_edge_length(ellipsoid.mesh)
        # sigma = 0.3 mean edges per axis (noise3d) or along the normal (noise): rms near it
        rms = np.sqrt((step ** 2).mean()) / edge
        assert (0.25 < rms < 0.35) if kind == "noise" else (0.45 < rms < 0.6)


def test_normal_noise_moves_along_normals(ellipsoid):
    moved = ops.normal_noise(ellipsoid.mesh, 0.3, np.random.default_rng(0)).mesh
    step = moved.vertices - ellipsoid.mesh.vertices
    normals = ops.vertex_normals(ellipsoid.mesh)
    tangential = step - (step * normals).sum(1, keepdims=True) * normals
    assert np.abs(tangential).max() < 1e-12


def test_refine_multiplies_faces_and_leaves_the_surface(ellipsoid):
    for factor in (2.0, 4.0):
        result = perturb_mesh(ellipsoid.mesh, Perturbation("refine", factor))
        mesh = result.mesh
        assert mesh.n_faces == int(factor * ellipsoid.mesh.n_faces)
        assert mesh.n_vertices == ellipsoid.mesh.n_vertices + (mesh.n_faces - ellipsoid.mesh.n_faces) // 2
        assert np.array_equal(mesh.vertices[: ellipsoid.mesh.n_vertices], ellipsoid.mesh.vertices)
        assert is_closed_manifold(mesh)
        assert surface_gap(mesh, ellipsoid.mesh) < 1e-9  # every new vertex is an edge midpoint
        assert np.isclose(mesh.area, ellipsoid.mesh.area, rtol=1e-12)


def test_decimate_keeps_the_fraction_and_stays_near_the_surface(ellipsoid):
    edge = ops.mean_edge_length(ellipsoid.mesh)
    for fraction, gap in ((0.5, 0.5), (0.25, 0.8)):
        mesh = perturb_mesh(ellipsoid.mesh, Perturbation("decimate", fraction)).mesh
        assert abs(mesh.n_vertices - fraction * ellipsoid.mesh.n_vertices) <= 0.05 * ellipsoid.mesh.n_vertices
        assert surface_gap(mesh, ellipsoid.mesh) < gap * edge  # measured 0.28 and 0.57 mean edges


def test_remesh_flips_keep_vertices_and_make_thin_triangles(ellipsoid):
    def thin_share(mesh):
        v = mesh.vertices[mesh.faces]
        smallest = np.full(len(v), np.inf)
        for i in range(3):
            u, w = v[:, (i + 1) % 3] - v[:, i], v[:, (i + 2) % 3] - v[:, i]
            cos = (u * w).sum(1) / np.linalg.norm(u, axis=1) / np.linalg.norm(w, axis=1)
            smallest = np.minimum(smallest, np.degrees(np.arccos(np.clip(cos, -1, 1))))
        return float((smallest < 15).mean())

    result = perturb_mesh(ellipsoid.mesh, Perturbation("remesh", 0.3))
    mesh = result.mesh
    assert np.array_equal(mesh.vertices, ellipsoid.mesh.vertices) and np.array_equal(result.vertex_map,
                                                                                     np.arange(mesh.n_vertices))
    assert mesh.n_faces == ellipsoid.mesh.n_faces and is_closed_manifold(mesh)
    assert not np.array_equal(np.sort(mesh.faces, 1), np.sort(ellipsoid.mesh.faces, 1))
    assert thin_share(mesh) > thin_share(ellipsoid.mesh) + 0.05  # measured 0.0 -> 0.10
    assert surface_gap(mesh, ellipsoid.mesh) < 0.3 * ops.mean_edge_length(ellipsoid.mesh)


def test_rotate_turns_by_the_level(ellipsoid):
    result = perturb_mesh(ellipsoid.mesh, Perturbation("rotate", 90.0))
    a = ellipsoid.mesh.vertices - ops.area_centroid(ellipsoid.mesh)
    b = result.mesh.vertices - ops.area_centroid(result.mesh)
    u, _, vt = np.linalg.svd(b.T @ a)
    rotation = u @ vt
    np.testing.assert_allclose(a @ rotation.T, b, atol=1e-12)
    assert np.isclose(np.degrees(np.arccos((np.trace(rotation) - 1) / 2)), 90.0, atol=1e-9)


def test_rotation_leaves_a_rotation_invariant_method_unchanged(ellipsoid):
    turned = perturb_sample(ellipsoid, Perturbation("rotate", 180.0), seed=3).sample
    params = EvalParams()
    method = CurvatureSaliency()
    clean = MeshEvaluator(ellipsoid, params).score(method.predict(ellipsoid.mesh), top_percent=5, min_separation=0.1)
    rotated = MeshEvaluator(turned, params).score(method.predict(turned.mesh), top_percent=5, min_separation=0.1)
    assert np.array_equal(clean.points, rotated.points)
    for (name, value), (other, moved) in zip(clean.metric_rows(), rotated.metric_rows(), strict=True):
        assert name == other and (value == moved or abs(value - moved) <= 1e-9 or (np.isnan(value) and np.isnan(moved)))


def test_holes_remove_discs_and_drop_the_gt_inside(ellipsoid):
    centre = int(ellipsoid.gt_points[1])
    result = ops.cut_holes(ellipsoid.mesh, 1, np.random.default_rng(0), radius=0.1, centres=np.array([centre]))
    assert result.vertex_map[centre] == -1
    assert result.mesh.n_faces < ellipsoid.mesh.n_faces
    kept = result.vertex_map >= 0
    np.testing.assert_array_equal(result.mesh.vertices[result.vertex_map[kept]], ellipsoid.mesh.vertices[kept])
    boundary = trimesh.Trimesh(result.mesh.vertices, result.mesh.faces, process=False).outline()
    assert len(boundary.entities) == 1  # one hole, one boundary loop
    # through the Sample: a hole at a GT vertex drops that point and counts it
    sample = perturb_sample(ellipsoid, Perturbation("holes", 4.0), seed=0)
    assert sample.gt_dropped == len(ellipsoid.gt_points) - len(sample.sample.gt_points)
    assert sample.transfer_max == 0.0


def test_transfer_goes_to_the_nearest_corner_of_the_closest_face():
    square = Mesh(np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float), np.array([[0, 1, 2], [0, 2, 3]]))
    points = np.array([[0.9, 0.2, 0.3], [0.1, 0.8, -0.2], [0.45, 0.4, 0.0]])
    assert transfer_points(points, square).tolist() == [1, 3, 0]


def test_decimate_transfer_moves_gt_a_little_and_is_recorded(ellipsoid):
    sample = perturb_sample(ellipsoid, Perturbation("decimate", 0.25))
    moved = np.linalg.norm(sample.sample.mesh.vertices[sample.sample.gt_points][:, None]
                           - ellipsoid.mesh.vertices[ellipsoid.gt_points][None], axis=2).min(1)
    scale = np.sqrt(ellipsoid.mesh.area)
    assert 0 < sample.transfer_max <= 0.1 and moved.max() / scale <= sample.transfer_max + 1e-12
    assert sample.sample.mesh_id == "ellipsoid~decimate@0.25" and sample.clean_id == "ellipsoid"


def test_perturbations_are_deterministic_under_a_seed(ellipsoid, tmp_path):
    from bench.cache import GeometryCache

    cache = GeometryCache(tmp_path)
    for label in ("noise@0.3", "remesh@0.3", "rotate@30", "holes@2"):
        p = Perturbation.from_label(label)
        a, b = perturb_sample(ellipsoid, p, seed=5), perturb_sample(ellipsoid, p, seed=5, cache=cache)
        c = perturb_sample(ellipsoid, p, seed=5, cache=cache)  # from the cache
        for other in (b, c):
            assert np.array_equal(a.sample.mesh.vertices, other.sample.mesh.vertices)
            assert np.array_equal(a.sample.mesh.faces, other.sample.mesh.faces)
            assert np.array_equal(a.sample.gt_points, other.sample.gt_points)
        different = perturb_sample(ellipsoid, p, seed=6)
        assert not (np.array_equal(a.sample.mesh.vertices, different.sample.mesh.vertices)
                    and np.array_equal(a.sample.mesh.faces, different.sample.mesh.faces))
    assert cache.hits == 4


def test_specs_parse_and_refuse_with_one_line():
    assert [p.label for p in parse_perturbations("noise,decimate@0.5")] == ["noise@0.1", "noise@0.3", "noise@0.5",
                                                                            "decimate@0.5"]
    assert len(parse_perturbations("all")) == sum(len(KINDS[k][0]) for k in
                                                  ("noise", "decimate", "refine", "remesh", "rotate", "holes"))
    for bad, needle in (("nosie", "did you mean 'noise'"), ("decimate@2", "out of range"),
                        ("refine@0.5", "out of range"), ("holes@1.5", "out of range"), ("noise@x", "kind@level")):
        with pytest.raises(PerturbationError, match=needle) as info:
            parse_perturbations(bad)
        assert "\n" not in str(info.value)
