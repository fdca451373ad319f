"""Property-based tests (hypothesis) of mesh loading and `bench predict`.

- Random valid meshes written in every supported format load back with the same triangles
  (same area, same face count).
- Random corruptions of valid files (bytes flipped, cut, inserted) never raise anything but
  MeshLoadError, and whatever loads is a valid mesh (finite float64 vertices, int64 faces in
  range, no degenerate or duplicate face).
- `bench predict` on random valid meshes exits 0 with finite points on the mesh.
"""
from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bench.cli import main
from geometry.io import MeshLoadError, MeshRepairWarning, load_mesh

FORMATS = ("obj", "off", "ply", "stl")
# derandomize: the same examples on every run, so that CI is reproducible (a failure found by
# chance once would otherwise come and go between runs)
SETTINGS = settings(max_examples=40, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])
FLOAT32_FORMATS = ("ply", "stl")  # what trimesh writes their coordinates as


@st.composite
def meshes(draw) -> trimesh.Trimesh:
    """A closed triangle mesh: an icosphere or a box, non-uniformly scaled, rotated, shifted."""
    kind = draw(st.sampled_from(["sphere0", "sphere1", "sphere2", "box", "capsule"]))
    if kind.startswith("sphere"):
        mesh = trimesh.creation.icosphere(int(kind[-1]))
    elif kind == "box":
        mesh = trimesh.creation.box()
    else:
        mesh = trimesh.creation.capsule(height=1.0, radius=0.3, count=[6, 6])
    scale = np.array([draw(st.floats(0.05, 20.0)) for _ in range(3)])
    mesh.apply_scale(scale)
    angles = [draw(st.floats(-np.pi, np.pi)) for _ in range(3)]
    mesh.apply_transform(trimesh.transformations.euler_matrix(*angles))
    mesh.apply_translation([draw(st.floats(-100.0, 100.0)) for _ in range(3)])
    return mesh


def _load_quietly(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshRepairWarning)
        return load_mesh(path)


def _assert_valid(mesh) -> None:
    assert mesh.vertices.dtype == np.float64 and np.isfinite(mesh.vertices).all()
    assert mesh.faces.dtype == np.int64 and mesh.faces.min() >= 0 and mesh.faces.max() < mesh.n_vertices
    f = mesh.faces
    assert ((f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])).all()
    assert len(np.unique(np.sort(f, axis=1), axis=0)) == len(f)


@SETTINGS
@given(mesh=meshes(), fmt=st.sampled_from(FORMATS))
def test_valid_meshes_round_trip_in_every_format(mesh, fmt, tmp_path):
    path = tmp_path / f"m.{fmt}"
    mesh.export(path)
    loaded = _load_quietly(path)
    _assert_valid(loaded)
    assert loaded.n_faces == len(mesh.faces)
    written = mesh.vertices.astype(np.float32).astype(np.float64) if fmt in FLOAT32_FORMATS else mesh.vertices
    assert loaded.area == pytest.approx(trimesh.Trimesh(written, mesh.faces, process=False).area, rel=1e-6)


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(fmt=st.sampled_from(FORMATS), edits=st.lists(
    st.tuples(st.sampled_from(["flip", "cut", "insert"]), st.floats(0.0, 1.0), st.binary(min_size=1, max_size=8)),
    min_size=1, max_size=4))
def test_corrupted_files_raise_only_mesh_load_errors(fmt, edits, tmp_path):
    exported = trimesh.creation.icosphere(1).export(file_type=fmt)
    data = bytearray(exported.encode() if isinstance(exported, str) else exported)
    for action, where, payload in edits:
        i = int(where * (len(data) - 1)) if data else 0
        if action == "flip" and data:
            data[i] ^= payload[0] or 0xFF
        elif action == "cut":
            del data[i:]
        else:
            data[i:i] = payload
    path = tmp_path / f"c.{fmt}"
    path.write_bytes(bytes(data))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            loaded = load_mesh(path)
    except MeshLoadError as exc:
        assert str(path) in str(exc) and "\n" not in str(exc)
        return
    _assert_valid(loaded)


@settings(max_examples=12, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(mesh=meshes(), fmt=st.sampled_from(FORMATS), method=st.sampled_from(["curvature", "msg", "random"]))
def test_predict_on_random_meshes_gives_points_on_the_mesh(mesh, fmt, method, tmp_path, capsys):
    path = tmp_path / f"p.{fmt}"
    mesh.export(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["predict", str(path), "--method", method, "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    from geometry.io import load_mesh_with_map

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loaded = load_mesh_with_map(path)
    for point in result["points"]:  # ids of the file, which the loader maps onto the repaired mesh
        file_id = point["vertex"]
        assert 0 <= file_id < len(loaded.vertex_map) and np.isfinite(point["saliency"])
        assert loaded.vertex_map[file_id] >= 0
        np.testing.assert_allclose(point["xyz"], loaded.mesh.vertices[loaded.vertex_map[file_id]])
