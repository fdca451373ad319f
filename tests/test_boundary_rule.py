"""The boundary rule of the angle deficit (geometry.curvature.BOUNDARY_RULES) as the methods use it,
and the rebuild of units recorded before the rule was an option."""
from __future__ import annotations

import numpy as np

from bench.robustness import recorded_options
from geometry.curvature import boundary_vertex_mask
from geometry.mesh import Mesh
from methods.learning.config import config_from_dict, resolve_config
from methods.registry import create_method
from tests.meshes import spiky_sphere


def flat_sheet(n: int = 6) -> tuple[Mesh, np.ndarray]:
    """An n x n grid of unit squares in the plane, and the mask of its rim vertices off the corners."""
    xs, ys = np.meshgrid(np.arange(n + 1.0), np.arange(n + 1.0), indexing="ij")
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    faces = np.concatenate([np.stack([idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()], 1),
                            np.stack([idx[:-1, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()], 1)])
    mesh = Mesh(np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1), faces)
    straight = boundary_vertex_mask(faces, mesh.n_vertices)
    straight[idx[[0, 0, n, n], [0, n, 0, n]]] = False
    return mesh, straight


def test_a_straight_rim_is_flat_under_the_geodesic_rule_and_a_cone_under_the_deficit_rule():
    mesh, straight = flat_sheet()
    paper = create_method("curvature", boundary="deficit", smoothing_steps=0).predict(mesh)
    turning = create_method("curvature", smoothing_steps=0).predict(mesh)  # the default: geodesic
    rim = boundary_vertex_mask(mesh.faces, mesh.n_vertices)
    np.testing.assert_allclose(paper[~rim], 0, atol=1e-9)
    assert paper[straight].min() > 1.0  # pi over a vertex area of at most 1
    np.testing.assert_allclose(turning[straight], 0, atol=1e-9)
    np.testing.assert_allclose(turning[~rim], 0, atol=1e-9)


def test_the_rules_agree_on_a_closed_mesh_for_curvature_and_schellingformer_tokens():
    from methods.learning.features import face_tokens

    mesh = spiky_sphere(subdivisions=3)[0]
    np.testing.assert_array_equal(create_method("curvature", boundary="deficit").predict(mesh),
                                  create_method("curvature").predict(mesh))
    np.testing.assert_array_equal(face_tokens(mesh, curv_boundary="deficit")[1], face_tokens(mesh)[1])


def test_units_recorded_before_the_option_are_rebuilt_with_the_old_rule():
    before = {"method": "curvature", "options": {}, "method_config": {"smoothing_steps": 2, "area_normalised": True}}
    assert recorded_options(before) == {"boundary": "deficit"}
    now = {"method": "curvature", "options": {}, "method_config": {"boundary": "geodesic"}}
    assert recorded_options(now) == {}
    assert recorded_options({"method": "msg", "options": {"scales": 3}, "method_config": {}}) == {"scales": 3}
    old = resolve_config("schellingformer", "region", "tiny").to_dict()
    old.pop("curv_boundary")
    assert config_from_dict(old).curv_boundary == "deficit"
    assert resolve_config("schellingformer", "region", "tiny").curv_boundary == "geodesic"
