"""`bench predict --save-saliency FILE.npy --save-ply FILE.ply`: the map for other tools, in the
file's vertex order, and a PLY that MeshLab and polyscope show coloured by it."""
from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from bench.cli import main


@pytest.fixture()
def duplicated(tmp_path):
    """An icosphere OBJ with one vertex written twice (merged on load): file ids != mesh ids."""
    sphere = trimesh.creation.icosphere(3)
    vertices = np.vstack([sphere.vertices[:5], sphere.vertices[:1], sphere.vertices[5:]])
    faces = np.where(sphere.faces >= 5, sphere.faces + 1, sphere.faces)
    faces[::7] = np.where(faces[::7] == 0, 5, faces[::7])  # some faces use the copy
    path = tmp_path / "dup.obj"
    trimesh.Trimesh(vertices + 0.01 * np.sin(7 * vertices), faces, process=False).export(path)
    return path, len(vertices)


def test_saved_map_and_ply_match_what_predict_reports(duplicated, tmp_path, capsys):
    path, n_file = duplicated
    npy, ply = tmp_path / "out" / "map.npy", tmp_path / "out" / "map.ply"
    with pytest.warns(Warning, match="repaired on load"):
        assert main(["predict", str(path), "--json", "--save-saliency", str(npy), "--save-ply", str(ply)]) == 0
    result = json.loads(capsys.readouterr().out)
    saliency = np.load(npy)
    assert saliency.shape == (n_file,) and result["saliency_file"] == str(npy)
    for point in result["points"]:  # ids and values of the file
        assert saliency[point["vertex"]] == pytest.approx(point["saliency"])
    np.testing.assert_array_equal(saliency[0], saliency[5])  # the copy shows its representative's value
    shown = trimesh.load(ply, process=False)
    quality = shown.metadata["_ply_raw"]["vertex"]["data"]["quality"]
    assert len(shown.vertices) == result["n_vertices_after_repair"] == n_file - 1
    from geometry.io import load_mesh_with_map

    with pytest.warns(Warning, match="repaired on load"):
        vertex_map = load_mesh_with_map(path).vertex_map  # file id -> mesh id
    np.testing.assert_allclose(quality[vertex_map], saliency, rtol=1e-6)
    red = np.all(shown.visual.vertex_colors[:, :3] == (230, 30, 30), axis=1)
    assert red.sum() == len(result["points"])


@pytest.mark.parametrize("flag, name", [("--save-saliency", "map.txt"), ("--save-ply", "map.obj")])
def test_a_wrong_file_kind_is_one_line(flag, name, duplicated, tmp_path, capsys):
    path, _ = duplicated
    with pytest.warns(Warning, match="repaired on load"):
        assert main(["predict", str(path), flag, str(tmp_path / name)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("bench: error:") and flag in err and len(err.splitlines()) == 1
