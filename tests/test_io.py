"""Bad inputs give a clear error naming the file, or a documented repair."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from geometry.io import MeshLoadError, MeshRepairWarning, load_mesh, load_mesh_with_map


def write_obj(path, vertices, faces):
    lines = [f"v {x} {y} {z}" for x, y, z in vertices]
    lines += ["f " + " ".join(str(i + 1) for i in face) for face in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def write_off(path, vertices, faces):
    lines = ["OFF", f"{len(vertices)} {len(faces)} 0"]
    lines += [f"{x} {y} {z}" for x, y, z in vertices]
    lines += [f"{len(face)} " + " ".join(str(i) for i in face) for face in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


TETRA_V = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
TETRA_F = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]


def test_loads_clean_tetrahedron(tmp_path):
    mesh = load_mesh(write_off(tmp_path / "t.off", TETRA_V, TETRA_F))
    assert mesh.n_vertices == 4 and mesh.n_faces == 4 and mesh.name == "t"


def test_empty_file(tmp_path):
    path = tmp_path / "empty.obj"
    path.write_text("")
    with pytest.raises(MeshLoadError, match=r"empty\.obj: file is empty"):
        load_mesh(path)


def test_missing_file(tmp_path):
    with pytest.raises(MeshLoadError, match="does not exist"):
        load_mesh(tmp_path / "nope.off")


def test_nan_coordinates(tmp_path):
    vertices = [(0, 0, 0), (1, 0, 0), (float("nan"), 1, 0), (0, 0, 1)]
    path = write_off(tmp_path / "nan.off", vertices, TETRA_F)
    with pytest.raises(MeshLoadError, match=r"nan\.off: 1 vertices have NaN"):
        load_mesh(path)


def test_out_of_range_index(tmp_path):
    path = write_off(tmp_path / "bad.off", TETRA_V, TETRA_F[:3] + [(1, 2, 9)])
    with pytest.raises(MeshLoadError, match=r"bad\.off: .*(out of range|outside the range)"):
        load_mesh(path)


def test_quad_faces_are_triangulated(tmp_path):
    cube_v = [(x, y, z) for x in (0, 1) for y in (0, 1) for z in (0, 1)]
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    mesh = load_mesh(write_off(tmp_path / "cube.off", cube_v, quads))
    assert mesh.n_faces == 12 and mesh.n_vertices == 8
    assert mesh.area == pytest.approx(6.0)


def test_duplicate_vertices_are_merged_with_map(tmp_path):
    # The tetrahedron with its last face using a copy of vertex 0 (index 4).
    vertices = TETRA_V + [(0, 0, 0)]
    faces = TETRA_F[:3] + [(1, 2, 3)]
    faces[1] = (4, 1, 3)
    path = write_off(tmp_path / "dup.off", vertices, faces)
    with pytest.warns(MeshRepairWarning, match="1 merged vertices"):
        loaded = load_mesh_with_map(path)
    assert loaded.mesh.n_vertices == 4
    assert loaded.vertex_map[4] == loaded.vertex_map[0]
    assert loaded.repairs["merged_vertices"] == 1


def test_degenerate_faces_dropped_with_count(tmp_path):
    path = write_off(tmp_path / "deg.off", TETRA_V, TETRA_F + [(0, 0, 1), (1, 1, 1)])
    with pytest.warns(MeshRepairWarning, match="2 degenerate faces"):
        mesh = load_mesh(path)
    assert mesh.n_faces == 4


def test_unreferenced_vertex_dropped(tmp_path):
    path = write_off(tmp_path / "extra.off", TETRA_V + [(5, 5, 5)], TETRA_F)
    with pytest.warns(MeshRepairWarning, match="1 unreferenced vertices"):
        loaded = load_mesh_with_map(path)
    assert loaded.vertex_map.tolist() == [0, 1, 2, 3, -1]


def test_garbage_file(tmp_path):
    path = tmp_path / "junk.ply"
    path.write_bytes(b"\x00\x01 not a ply at all")
    with pytest.raises(MeshLoadError, match=r"junk\.ply"):
        load_mesh(path)


def test_unsupported_suffix(tmp_path):
    path = tmp_path / "mesh.xyz"
    path.write_text("1 2 3\n")
    with pytest.raises(MeshLoadError, match="unsupported format"):
        load_mesh(path)


def test_real_meshes_load(shared_meshes):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshRepairWarning)
        spot = load_mesh(shared_meshes / "spot.obj")
    # UV seams split spot into 13 parts unless vertices are merged by position.
    from geometry.topology import connected_components

    assert len(np.unique(connected_components(spot.faces, spot.n_vertices))) == 1


def _sphere():
    import trimesh

    return trimesh.creation.icosphere(2)


def test_duplicate_faces_are_dropped_and_reported(tmp_path):
    sphere = _sphere()
    path = tmp_path / "dup.obj"
    write_obj(path, sphere.vertices, np.vstack([sphere.faces, sphere.faces[:50], sphere.faces[:5, ::-1]]))
    with pytest.warns(MeshRepairWarning, match="55 duplicate faces"):
        loaded = load_mesh_with_map(path)
    assert loaded.mesh.n_faces == len(sphere.faces) and loaded.repairs["duplicate_faces"] == 55
    np.testing.assert_allclose(loaded.mesh.area, sphere.area)


@pytest.mark.parametrize("kind, message", [
    ("garbage", "not a valid OBJ file"), ("truncated_stl", "truncated or damaged binary STL"),
    ("vertices_only", "162 vertices but no faces"), ("point_cloud", "162 vertices but no faces"),
    ("huge", "coordinates too large"), ("folder", "is a folder"),
])
def test_bad_files_name_the_problem(kind, message, tmp_path):
    import os

    import trimesh

    sphere = _sphere()
    path = {"garbage": tmp_path / "g.obj", "truncated_stl": tmp_path / "t.stl", "vertices_only": tmp_path / "v.obj",
            "point_cloud": tmp_path / "c.ply", "huge": tmp_path / "h.obj", "folder": tmp_path / "d.obj"}[kind]
    if kind == "garbage":
        path.write_bytes(np.random.default_rng(0).integers(0, 256, 3000, dtype=np.uint8).tobytes())
    elif kind == "truncated_stl":
        data = sphere.export(file_type="stl")
        path.write_bytes(data[: len(data) // 2 + 7])
    elif kind == "vertices_only":
        path.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in sphere.vertices))
    elif kind == "point_cloud":
        trimesh.PointCloud(sphere.vertices).export(path)
    elif kind == "huge":  # far from the origin for its size: scaling cannot help, squared lengths overflow
        write_obj(path, sphere.vertices + 1e160, sphere.faces)
    else:
        os.mkdir(path)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no numpy overflow noise on the way
        with pytest.raises(MeshLoadError, match=message) as err:
            load_mesh(path)
    assert str(path) in str(err.value)


def test_valid_files_that_look_odd_are_read(tmp_path):
    import os

    sphere = _sphere()
    latin1 = tmp_path / "latin1.obj"
    latin1.write_bytes(b"# mod\xe8le caf\xe9\n" + sphere.export(file_type="obj").encode())
    assert load_mesh(latin1).n_faces == len(sphere.faces)
    odd_name = os.path.join(os.fsencode(tmp_path), b"caf\xe9.obj")
    with open(odd_name, "wb") as handle:
        handle.write(sphere.export(file_type="obj").encode())
    assert load_mesh(os.fsdecode(odd_name)).n_faces == len(sphere.faces)


def _cut(text: str, drop: int) -> str:
    return "\n".join(text.splitlines()[:-drop]) + "\n"


@pytest.mark.parametrize("suffix", ["off", "ply"])
def test_a_header_promising_more_elements_than_the_file_holds_is_refused(suffix, tmp_path):
    sphere = _sphere()
    whole = tmp_path / f"whole.{suffix}"
    if suffix == "off":
        write_off(whole, sphere.vertices, sphere.faces)
    else:
        whole.write_bytes(sphere.export(file_type="ply", encoding="ascii"))
    assert load_mesh(whole).n_faces == len(sphere.faces)  # the whole file is read as it is
    for drop, what in ((3, "faces"), (len(sphere.faces) + 5, "vertices")):
        short = tmp_path / f"short_{what}.{suffix}"
        short.write_text(_cut(whole.read_text(), drop))
        with pytest.raises(MeshLoadError, match="cut short") as err:
            load_mesh(short)
        assert str(short) in str(err.value) and len(str(err.value).splitlines()) == 1


def test_binary_ply_and_odd_off_headers_are_read():
    """Headers the count check cannot read with certainty are left to the reader, never refused."""
    import tempfile
    from pathlib import Path

    sphere = _sphere()
    with tempfile.TemporaryDirectory() as folder:
        binary = Path(folder) / "b.ply"
        binary.write_bytes(sphere.export(file_type="ply"))
        assert load_mesh(binary).n_faces == len(sphere.faces)
        commented = Path(folder) / "c.off"
        write_off(commented, sphere.vertices, sphere.faces)
        lines = commented.read_text().splitlines()
        commented.write_text("\n".join([lines[0], "# made by hand", f"{lines[1]}", *lines[2:]]) + "\n")
        assert load_mesh(commented).n_faces == len(sphere.faces)
        one_line = Path(folder) / "o.off"
        one_line.write_text("\n".join([f"OFF {lines[1]}", *lines[2:]]) + "\n")
        assert load_mesh(one_line).n_faces == len(sphere.faces)


@pytest.mark.parametrize("scale", [1e30, 2.0 ** -100, 1e-12, 3e8])
def test_the_answer_does_not_depend_on_the_units(scale, tmp_path):
    """A mesh in metres, light years or Planck lengths gives the same curvature map and points."""
    from geometry.geodesic import GeodesicSolver
    from methods.curvature_saliency import CurvatureSaliency
    from metrics.extraction import extract_points, normalise_saliency
    from tests.meshes import spiky_sphere

    mesh, _, _ = spiky_sphere(subdivisions=3)
    reference = load_mesh(write_obj(tmp_path / "unit.obj", mesh.vertices, mesh.faces))
    with pytest.warns(MeshRepairWarning, match="scaled by 2\\^") if not 2.0 ** -20 < scale < 2.0 ** 20 \
            else warnings.catch_warnings():
        scaled = load_mesh_with_map(write_obj(tmp_path / "scaled.obj", mesh.vertices * scale, mesh.faces))
    exponent = scaled.repairs["scaled_by_power_of_two"]
    assert (exponent == 0) == (2.0 ** -20 < scale < 2.0 ** 20)
    assert 1.0 <= np.ptp(scaled.mesh.vertices, axis=0).max() < 2.0 or exponent == 0

    def answer(m):
        saliency = normalise_saliency(CurvatureSaliency().predict(m))
        solver = GeodesicSolver(m)
        points = extract_points(saliency=saliency,
                                distance_from=lambda v, within: solver.from_source(v) / np.sqrt(m.area),
                                top_percent=5.0, min_separation=0.2)
        return saliency, points

    ref_map, ref_points = answer(reference)
    map_, points = answer(scaled.mesh)
    np.testing.assert_allclose(map_, ref_map, atol=1e-9)
    np.testing.assert_array_equal(points, ref_points)
