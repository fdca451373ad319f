"""Synthetic v2 (shapes/synthetic/v2.py): one shape per class, its landmark rules and its ablations."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from shapes.statistics import pose_consistency
from shapes.synthetic.assembly import KIND_PRIORITY, LANDMARK_KINDS
from shapes.synthetic.meshing import GT_MIN_SPACING
from shapes.synthetic.v2 import CATEGORIES, CATEGORY_DESCRIPTIONS, MAX_GT, V2Options, generate_shape

GENUS = {"cup": {1}, "mech": {1}, "glasses": {2}, "chair": {0, 1}}  # every other class is genus 0


@pytest.fixture(scope="module")
def shapes():
    return [generate_shape(i) for i in range(len(CATEGORIES))]


def test_classes_mirror_the_real_collection():
    assert len(CATEGORIES) == 16 and set(CATEGORY_DESCRIPTIONS) == set(CATEGORIES)
    assert {"human", "fourleg", "ant", "octopus", "hand", "cup", "chair", "table", "glasses", "airplane",
            "plier", "fish", "spring", "vase"} <= set(CATEGORIES)
    assert all("GT" in text for text in CATEGORY_DESCRIPTIONS.values())
    assert set(KIND_PRIORITY) == set(LANDMARK_KINDS)


@pytest.mark.slow
def test_meshes_are_valid_and_of_their_class(shapes):
    for i, s in enumerate(shapes):
        assert s.category == CATEGORIES[i] and s.mesh_id == f"{s.category}-{i:04d}"
        assert s.vertices.dtype == np.float64 and s.faces.dtype == np.int64 and s.gt_points.dtype == np.int64
        assert not s.vertices.flags.writeable and not s.faces.flags.writeable
        mesh = trimesh.Trimesh(s.vertices, s.faces, process=False)
        assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0, s.mesh_id
        assert len(mesh.split(only_watertight=False)) == 1, s.mesh_id
        assert (2 - mesh.euler_number) // 2 in GENUS.get(s.category, {0}), s.mesh_id


def test_landmarks_are_spaced_labelled_and_not_only_extremities(shapes):
    interior_classes = 0
    for s in shapes:
        assert 2 <= len(s.gt_points) <= MAX_GT and len(s.gt_kinds) == len(s.gt_points)
        assert set(s.gt_kinds) <= set(LANDMARK_KINDS)
        assert len(np.unique(s.gt_points)) == len(s.gt_points)
        pts = s.vertices[s.gt_points]
        dist = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + 1e9 * np.eye(len(pts))
        area = trimesh.Trimesh(s.vertices, s.faces, process=False).area
        assert dist.min() >= GT_MIN_SPACING * np.sqrt(area) * (1 - 1e-9), s.mesh_id
        interior_classes += any(kind != "extremity" for kind in s.gt_kinds)
    assert interior_classes >= 12
    assert np.median([len(s.gt_points) for s in shapes]) >= 10


def test_human_is_upright_and_facing_forward(shapes):
    human = shapes[CATEGORIES.index("human")]
    v, kinds = human.vertices[human.gt_points], human.gt_kinds
    head = v[0]  # the first rule is the top of the head
    assert kinds[0] == "extremity" and head[2] == pytest.approx(human.vertices[:, 2].max(), abs=0.05)
    centres = v[[i for i, k in enumerate(kinds) if k == "centre"]]  # chest and navel, on the front
    assert (centres[:, 0] > np.median(human.vertices[:, 0])).all()


@pytest.mark.slow
def test_deterministic_and_independent_of_dataset_size():
    a, b = generate_shape(3, seed=1), generate_shape(3, seed=1, n_shapes=4)
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.gt_points, b.gt_points)
    assert not np.array_equal(generate_shape(3, seed=2).vertices, a.vertices)
    with pytest.raises(IndexError):
        generate_shape(4, n_shapes=4)


def test_pose_ablation_changes_only_the_pose():
    canonical, rotated = generate_shape(0), generate_shape(0, options=V2Options(pose="random"))
    assert np.array_equal(canonical.faces, rotated.faces) and np.array_equal(canonical.gt_points, rotated.gt_points)
    d0 = np.linalg.norm(canonical.vertices[1:] - canonical.vertices[:-1], axis=1)
    d1 = np.linalg.norm(rotated.vertices[1:] - rotated.vertices[:-1], axis=1)
    np.testing.assert_allclose(d1 / d1.sum(), d0 / d0.sum(), rtol=1e-9, atol=1e-15)  # rigid up to scale


@pytest.mark.slow
def test_pose_is_consistent_within_a_class_and_random_pose_is_not():
    def axes(options):
        rows = []
        for i in (0, 16, 32, 48):
            s = generate_shape(i, options=options)
            m = trimesh.Trimesh(s.vertices, s.faces, process=False)
            q = m.triangles_center - m.center_mass
            cov = (q * m.area_faces[:, None]).T @ q
            rows.append({"category": s.category, "major_axis": np.linalg.eigh(cov)[1][:, -1]})
        return rows

    assert pose_consistency(axes(V2Options())) > 0.95
    assert pose_consistency(axes(V2Options(pose="random"))) < 0.8


@pytest.mark.slow
def test_landmark_ablation_keeps_the_extremities_of_the_same_mesh():
    full, ends = generate_shape(1), generate_shape(1, options=V2Options(landmarks="extremities"))
    assert np.array_equal(full.vertices, ends.vertices)
    assert set(ends.gt_kinds) == {"extremity"} and len(ends.gt_points) < len(full.gt_points)
    assert set(full.gt_points[[k == "extremity" for k in full.gt_kinds]]) <= set(ends.gt_points)
    for category in ("cup", "mech", "vase", "spring"):  # few or no free ends: corners, then centres
        index = CATEGORIES.index(category)
        shape = generate_shape(index, options=V2Options(landmarks="extremities"))
        assert len(shape.gt_points) >= 2 and set(shape.gt_kinds) <= {"extremity", "corner", "centre"}
        assert np.array_equal(shape.vertices, generate_shape(index).vertices)  # the same mesh, always


@pytest.mark.slow
def test_resolution_ablation_uses_v1_face_counts():
    for i in range(4):
        s = generate_shape(i, options=V2Options(resolution="v1"))
        assert len(s.faces) <= 1.3 * 8000 + 200


@pytest.mark.slow
def test_real_size_resolution_draws_the_real_face_counts_and_leaves_real_like_alone():
    from shapes.synthetic.v2 import FACE_RANGES, MAX_MC_FACES

    faces = [len(generate_shape(i, options=V2Options(resolution="real-size")).faces) for i in range(8)]
    assert min(faces) >= 0.7 * 4000 and max(faces) <= 1.3 * 56000 and max(faces) > 36000
    # the marching-cubes cap grows with the target only past every real-like target
    assert max(high for _, (_, high) in FACE_RANGES["real-like"]) * 2.5 <= MAX_MC_FACES


def test_bad_option_names_the_option():
    with pytest.raises(ValueError, match="pose='sideways'"):
        V2Options(pose="sideways")
