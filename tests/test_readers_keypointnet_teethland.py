"""The KeypointNet and 3DTeethLand readers, on tiny hand-made files in the published formats."""
from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
import trimesh

from shapes.catalog import canonical_dataset, load_samples, parse_dataset_ref
from shapes.errors import DatasetError
from shapes.keypointnet import carry_record, carry_records, published_splits

# A unit-corner tetrahedron: vertex ids are kept on load (nothing to merge or drop).
TETRA_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
TETRA_F = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
TETRA_AREA = 1.5 + math.sqrt(3) / 2  # three right triangles of area 1/2 and one equilateral of side sqrt(2)
CHAIR, PLANE = "03001627", "02691156"
# trimesh splits the OBJ fixture's vertices by material; geometry.io merges them back and says so
pytestmark = pytest.mark.filterwarnings("ignore::geometry.io.MeshRepairWarning")


def write_ply(path, vertices=TETRA_V, faces=TETRA_F):
    """ASCII PLY as KeypointNet ships them (positions, normals, colours; uchar/int face lists)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = ["ply", "format ascii 1.0", f"element vertex {len(vertices)}", *[f"property float {a}" for a in "xyz"],
             *[f"property float n{a}" for a in "xyz"], *[f"property uchar {c}" for c in ("red", "green", "blue")],
             f"element face {len(faces)}", "property list uchar int vertex_indices", "end_header",
             *[f"{x:.6f} {y:.6f} {z:.6f} 0 0 1 200 200 200" for x, y, z in vertices],
             *[f"3 {a} {b} {c}" for a, b, c in faces]]
    path.write_text("\n".join(lines) + "\n")


def write_obj_two_materials(path):
    """The tetrahedron as an OBJ whose faces alternate between two materials (as ShapeNet's do):
    trimesh regroups such faces by material, the annotation's face_index counts them in file order."""
    path.parent.mkdir(parents=True, exist_ok=True)
    body = [f"v {x:g} {y:g} {z:g}" for x, y, z in TETRA_V]
    for k, (a, b, c) in enumerate(TETRA_F):
        body += [f"usemtl m{k % 2}", f"f {a + 1} {b + 1} {c + 1}"]
    path.write_text("\n".join(body) + "\n")


def keypoint(face, uv, semantic=0, **extra):
    return {"xyz": [0.0, 0.0, 0.0], "rgb": [1, 2, 3], "semantic_id": semantic, "pcd_info": {"point_index": 7},
            "mesh_info": {"face_index": face, "face_uv": uv}, **extra}


CHAIR_KEYPOINTS = [  # hand-computed: P = uv @ corners of faces[face], nearest corner of that face
    keypoint(3, [0.6, 0.2, 0.2], 0),      # P (0.6, 0.2, 0.2) on face (1, 2, 3) -> vertex 1, |P - v1| = sqrt(0.24)
    keypoint(0, [0.1, 0.8, 0.1], 1),      # P (0.1, 0.8, 0) on face (0, 2, 1) -> vertex 2, sqrt(0.05)
    keypoint(1, [1.0, 0.0, 0.0], 2),      # P = vertex 0 exactly, 0
    keypoint(2, [0.05, 0.05, 0.9], 3),    # P (0, 0.9, 0.05) on face (0, 3, 2) -> vertex 2 again, sqrt(0.0125)
]
CHAIR_DISTANCES = [math.sqrt(0.24), math.sqrt(0.05), 0.0, math.sqrt(0.0125)]


def make_keypointnet(root, *, chair=None, all_only=False):
    """annotations/{chair,airplane}.json (+ all.json), a PLY chair, an OBJ airplane, splits/."""
    chair = [{"class_id": CHAIR, "model_id": "c1", "keypoints": CHAIR_KEYPOINTS,
              "symmetries": {"reflection": [], "rotation": []}}] if chair is None else chair
    plane = [{"class_id": PLANE, "model_id": "p1", "keypoints": [keypoint(1, [0.1, 0.8, 0.1], 4)]}]
    (root / "annotations").mkdir(parents=True)
    if all_only:
        (root / "annotations" / "all.json").write_text(json.dumps(chair + plane))
    else:
        (root / "annotations" / "chair.json").write_text(json.dumps(chair))
        (root / "annotations" / "airplane.json").write_text(json.dumps(plane))
        (root / "annotations" / "all.json").write_text("[]")  # ignored beside per-category files
    write_ply(root / "ShapeNetCore.v2.ply" / CHAIR / "c1.ply")
    write_obj_two_materials(root / "ShapeNetCore.v2" / PLANE / "p1" / "models" / "model_normalized.obj")
    (root / "splits").mkdir()
    (root / "splits" / "train.txt").write_text(f"{CHAIR}-c1\n")
    (root / "splits" / "val.txt").write_text("")
    (root / "splits" / "test.txt").write_text(f"{PLANE}-p1\n")
    return root


def test_keypointnet_vertices_distances_categories_and_splits(tmp_path):
    make_keypointnet(tmp_path)
    with pytest.warns(UserWarning, match=r"chair\.json: model 0 \(03001627-c1\): 1 points were carried to a "
                                         r"vertex another point already took"):
        samples = load_samples("keypointnet", data_root=tmp_path)
    by_id = {s.mesh_id: s for s in samples}
    assert sorted(by_id) == [f"{PLANE}-p1", f"{CHAIR}-c1"]
    chair, plane = by_id[f"{CHAIR}-c1"], by_id[f"{PLANE}-p1"]
    assert (chair.category, plane.category) == ("chair", "airplane")
    np.testing.assert_array_equal(chair.mesh.vertices, TETRA_V)
    assert chair.gt_points.tolist() == [0, 1, 2]  # the fourth keypoint repeats vertex 2
    record = carry_record(chair)
    assert record.vertices.tolist() == [1, 2, 0, 2] and record.duplicates == 1
    np.testing.assert_allclose(record.distances, np.array(CHAIR_DISTANCES) / math.sqrt(TETRA_AREA), rtol=1e-12)
    assert record.labels == (0, 1, 2, 3) and record.split == "train"
    # The OBJ: file face 1 is (0, 1, 3); P = 0.1 v0 + 0.8 v1 + 0.1 v3 = (0.8, 0, 0.1) -> vertex 1, sqrt(0.05).
    # (trimesh's material grouping makes its face 1 the file's face 3, (1, 2, 3), which would give vertex 2.)
    assert plane.gt_points.tolist() == [1] and carry_record(plane).split == "test"
    assert carry_record(plane).distances[0] == pytest.approx(math.sqrt(0.05) / math.sqrt(TETRA_AREA), rel=1e-12)
    report = carry_records(samples)
    assert report[f"{CHAIR}-c1"]["duplicates"] == 1 and report[f"{PLANE}-p1"]["labels"] == [4]
    json.dumps(report, allow_nan=False)  # JSON-ready
    assert published_splits(tmp_path) == {"train": [f"{CHAIR}-c1"], "val": [], "test": [f"{PLANE}-p1"]}


def test_keypointnet_xyz_gap_category_filter_all_json_and_nested_root(tmp_path):
    chair = [{"class_id": CHAIR, "model_id": "c1", "keypoints": [keypoint(3, [0.6, 0.2, 0.2], xyz=[0.6, 0.2, 0.2])]}]
    make_keypointnet(tmp_path / "KeypointNet", chair=chair)
    samples = load_samples("keypointnet[category=CHAIR]", data_root=tmp_path)  # root one folder up
    assert [s.mesh_id for s in samples] == [f"{CHAIR}-c1"]
    assert carry_record(samples[0]).extra["xyz_gap"].tolist() == [0.0]
    assert canonical_dataset("keypointnet[category=table+chair]") == "keypointnet[category=chair+table]"
    with pytest.raises(DatasetError, match=r"annotations: no category table \(known: airplane, chair\)"):
        load_samples("keypointnet[category=chair+table]", data_root=tmp_path)
    with pytest.raises(DatasetError, match=r"unknown option colour \(known: category, exact\)"):
        parse_dataset_ref("keypointnet[colour=red]")
    make_keypointnet(tmp_path / "only_all", chair=chair, all_only=True)
    samples = load_samples("keypointnet", data_root=tmp_path / "only_all")
    assert {s.mesh_id: s.category for s in samples} == {f"{CHAIR}-c1": "chair", f"{PLANE}-p1": "airplane"}


def _write_chair(root, chair):
    (root / "annotations" / "chair.json").write_text(json.dumps(chair) if not isinstance(chair, str) else chair)
    return re.escape(str(root / "annotations" / "chair.json"))


KP = r": model 0 \(03001627-c1\): keypoint "  # how messages name a keypoint of the chair fixture


def _model(**changes):
    model = {"class_id": CHAIR, "model_id": "c1", "keypoints": [keypoint(3, [0.6, 0.2, 0.2])]}
    model.update(changes)
    return [{k: v for k, v in model.items() if v is not None}]


@pytest.mark.parametrize("content, message", [
    ('[{"class_id": "03001627",', r": not valid JSON \(Expecting"),
    ({"class_id": CHAIR}, r": expected a JSON list of models, got a JSON dict"),
    (_model(class_id=None), r": model 0: missing 'class_id'"),
    (_model(model_id=None), r": model 0: missing 'model_id'"),
    (_model(keypoints=None), r": model 0: missing 'keypoints'"),
    (_model(keypoints=[{"semantic_id": 0, "xyz": [0, 0, 0]}]), KP + r"0: missing 'mesh_info'"),
    (_model(keypoints=[{"mesh_info": {"face_uv": [1, 0, 0]}}]), KP + r"0: missing 'mesh_info\.face_index'"),
    (_model(keypoints=[{"mesh_info": {"face_index": 0}}]), KP + r"0: missing 'mesh_info\.face_uv'"),
    (_model(keypoints=[keypoint(3, [1, 0, 0]), keypoint(4, [1, 0, 0])]),
     KP + r"1: 'mesh_info\.face_index' 4 out of range for .*c1\.ply \(4 faces\)"),
    (_model(keypoints=[keypoint(-1, [1, 0, 0])]), KP + r"0: 'mesh_info\.face_index' -1 out of range"),
    (_model(keypoints=[keypoint(1.5, [1, 0, 0])]), KP + r"0: 'mesh_info\.face_index' must be an integer"),
    (_model(keypoints=[keypoint(0, [0.5, 0.5])]), KP + r"0: 'mesh_info\.face_uv' must be a list of 3 numbers"),
    (_model(keypoints=[keypoint(0, [0.5, "a", 0.5])]), KP + r"0: 'mesh_info\.face_uv' must be a list of 3"),
    (_model(keypoints=[keypoint(0, [float("nan"), 0.5, 0.5])]), KP + r"0: 'mesh_info\.face_uv' has NaN"),
    (_model(keypoints=[keypoint(0, [0.5, 0.5, 0.5])]),
     KP + r"0: 'mesh_info\.face_uv' \[0\.5, 0\.5, 0\.5\] are not barycentric weights \(each >= 0, sum 1\.5"),
    (_model(keypoints=[keypoint(0, [1.5, -0.5, 0.0])]), KP + r"0: 'mesh_info\.face_uv' .* not barycentric"),
])
def test_keypointnet_malformed_annotation_names_file_and_field(tmp_path, content, message):
    make_keypointnet(tmp_path)
    name = _write_chair(tmp_path, content)
    with pytest.raises(DatasetError, match="^" + name + message) as info:
        load_samples("keypointnet", data_root=tmp_path)
    assert "\n" not in str(info.value)


def test_keypointnet_missing_mesh_and_bad_split_line(tmp_path):
    make_keypointnet(tmp_path)
    (tmp_path / "ShapeNetCore.v2.ply" / CHAIR / "c1.ply").unlink()
    with pytest.raises(DatasetError, match=re.escape(str(tmp_path / "annotations" / "chair.json"))
                       + r": model 0 \(03001627-c1\): mesh file missing \(no ShapeNetCore\.v2\.ply/03001627/c1\.ply"):
        load_samples("keypointnet", data_root=tmp_path)
    write_ply(tmp_path / "ShapeNetCore.v2.ply" / CHAIR / "c1.ply")
    (tmp_path / "splits" / "val.txt").write_text(f"{CHAIR}-c2\nc3\n")
    with pytest.raises(DatasetError, match=re.escape(str(tmp_path / "splits" / "val.txt"))
                       + r": line 2: expected <class_id>-<model_id>, got 'c3'"):
        load_samples("keypointnet", data_root=tmp_path)
    with pytest.raises(DatasetError, match=r"no annotations/ folder here or in"):
        load_samples("keypointnet", data_root=tmp_path / "splits")


# ---- 3DTeethLand ------------------------------------------------------------------------------

def scan_mesh():
    return trimesh.creation.icosphere(subdivisions=1, radius=10.0)  # mm, like a scan


def make_teethland(root, patient="01A6HAN6", jaw="upper", objects=None, *, separate=False):
    """<root>/<patient>/<patient>_<jaw>.obj and its __kpt.json (or, with separate, the landmarks in
    their own 3DTeethLand_landmarks_train/<jaw>/<patient>/ tree, as released)."""
    sphere = scan_mesh()
    folder = root / jaw / patient if separate else root / patient
    folder.mkdir(parents=True, exist_ok=True)
    sphere.export(folder / f"{patient}_{jaw}.obj")
    v = sphere.vertices
    if objects is None:
        objects = [{"key": "u0", "score": 0.5, "class": "Cusp", "coord": (v[5] * 1.02).tolist()},
                   {"key": "u1", "score": 0.5, "class": "Mesial", "coord": (v[9] * 0.99).tolist()},
                   {"key": "u2", "score": 0.5, "class": "FacialPoint", "coord": v[9].tolist()}]
    kpt_folder = root / "3DTeethLand_landmarks_train" / jaw / patient if separate else folder
    kpt_folder.mkdir(parents=True, exist_ok=True)
    kpt = kpt_folder / f"{patient}_{jaw}__kpt.json"
    kpt.write_text(json.dumps({"version": "1.1", "description": "landmarks", "key": f"{patient}_{jaw}",
                               "objects": objects}))
    return kpt


def test_teethland_vertices_distances_and_jaws(tmp_path):
    make_teethland(tmp_path, jaw="upper")
    make_teethland(tmp_path, patient="0EAKT1CU", jaw="lower", separate=True)
    with pytest.warns(UserWarning, match=r"1 points were carried to a vertex another point already took"):
        samples = load_samples("teethland", data_root=tmp_path)
    assert [(s.mesh_id, s.category) for s in samples] == [("01A6HAN6_upper", "upper"), ("0EAKT1CU_lower", "lower")]
    sphere = scan_mesh()
    np.testing.assert_allclose(samples[0].mesh.vertices, sphere.vertices, atol=1e-6)  # OBJ keeps 8 digits
    area = float(np.linalg.norm(np.cross(sphere.vertices[sphere.faces[:, 1]] - sphere.vertices[sphere.faces[:, 0]],
                                         sphere.vertices[sphere.faces[:, 2]] - sphere.vertices[sphere.faces[:, 0]]),
                                axis=1).sum() / 2)
    for sample in samples:
        assert sample.gt_points.tolist() == [5, 9]
        record = carry_record(sample)
        assert record.vertices.tolist() == [5, 9, 9] and record.duplicates == 1
        assert record.labels == ("Cusp", "Mesial", "FacialPoint") and record.split is None
        # radius 10: 2 % out is 0.2 mm, 1 % in is 0.1 mm, on the vertex is 0
        np.testing.assert_allclose(record.distances, np.array([0.2, 0.1, 0.0]) / math.sqrt(area), rtol=1e-5,
                                   atol=1e-9)


def _teeth_error(tmp_path, objects=None, payload=None):
    kpt = make_teethland(tmp_path, objects=objects)
    if payload is not None:
        kpt.write_text(payload)
    return kpt


@pytest.mark.parametrize("objects, payload, message", [
    (None, '{"version": "1.1", "key": "01A6HAN6_upper"}', r": missing 'objects' \(the list of landmarks\)"),
    (None, '{"objects": [', r": not valid JSON"),
    (None, '[1, 2]', r": expected a JSON object with 'objects', got a JSON list"),
    (None, '{"objects": {"class": "Cusp"}}', r": 'objects' must be a list"),
    ([{"key": "u0", "coord": [0, 0, 10]}], None, r": objects\[0\]: missing 'class'"),
    ([{"key": "u0", "class": "Cusp"}], None, r": objects\[0\]: missing 'coord'"),
    ([{"class": "Cusp", "coord": [0, 0, 10]}, {"class": "Cusp", "coord": [0, 10]}], None,
     r": objects\[1\]: 'coord' must be a list of 3 numbers, got \[0, 10\]"),
    ([{"class": "Cusp", "coord": [0, None, 10]}], None, r": objects\[0\]: 'coord' must be a list of 3 numbers"),
    ([{"class": "Cusp", "coord": [0, float("inf"), 10]}], None, r": objects\[0\]: 'coord' has NaN or infinite"),
    ([{"class": "Incisal", "coord": [0, 0, 10]}], None,
     r": objects\[0\]: unknown 'class' 'Incisal' \(known: Mesial, Distal, Cusp, InnerPoint, OuterPoint, FacialPoint\)"),
])
def test_teethland_malformed_landmarks_name_file_and_field(tmp_path, objects, payload, message):
    kpt = _teeth_error(tmp_path, objects, payload)
    with pytest.raises(DatasetError, match="^" + re.escape(str(kpt)) + message) as info:
        load_samples("teethland", data_root=tmp_path)
    assert "\n" not in str(info.value)


def test_teethland_missing_mesh_bad_name_and_empty_root(tmp_path):
    kpt = make_teethland(tmp_path)
    (kpt.parent / "01A6HAN6_upper.obj").unlink()
    with pytest.raises(DatasetError, match="^" + re.escape(str(kpt)) + r": mesh file missing \(no 01A6HAN6_upper\.obj"):
        load_samples("teethland", data_root=tmp_path)
    kpt.rename(kpt.with_name("01A6HAN6_middle__kpt.json"))
    with pytest.raises(DatasetError, match=r"01A6HAN6_middle__kpt\.json: file name must be "
                                           r"<patient id>_<upper\|lower>__kpt\.json"):
        load_samples("teethland", data_root=tmp_path)
    (tmp_path / "empty").mkdir()
    with pytest.raises(DatasetError, match=r"empty: no <patient id>_<upper\|lower>__kpt\.json landmark files"):
        load_samples("teethland", data_root=tmp_path / "empty")


# ---- bench datasets describe -------------------------------------------------------------------

@pytest.mark.parametrize("dataset", ["keypointnet", "teethland"])
def test_bench_datasets_describe_reads_the_fixture(tmp_path, capsys, dataset):
    from bench.cli import main

    root = tmp_path / "data"
    if dataset == "keypointnet":
        make_keypointnet(root)
    else:
        make_teethland(root)
        make_teethland(root, patient="0EAKT1CU", jaw="lower")
    with pytest.warns(UserWarning):
        assert main(["datasets", "describe", dataset, "--data-root", str(root), "--cache-dir", str(tmp_path / "c"),
                     "--json", str(tmp_path / "d.json")]) == 0
    table = capsys.readouterr().out
    assert f"| statistic | {dataset} | real collection |" in table
    assert re.search(r"\| meshes \| 2 \| 380 \|", table) and re.search(r"\| categories \| 2 \|", table)
    rows = json.loads((tmp_path / "d.json").read_text())["meshes"][dataset]
    assert sorted(r["category"] for r in rows) == (["airplane", "chair"] if dataset == "keypointnet"
                                                   else ["lower", "upper"])


# ---- exactly on the mesh: annotated points inserted as vertices ---------------------------------

def test_keypointnet_exact_puts_every_keypoint_on_a_vertex_at_its_point(tmp_path):
    make_keypointnet(tmp_path)
    assert canonical_dataset("keypointnet[exact=on]") == "keypointnet[exact=true]"
    assert canonical_dataset("keypointnet[exact=false]") == "keypointnet"  # the default, one name
    samples = {s.mesh_id: s for s in load_samples("keypointnet[exact=true]", data_root=tmp_path)}
    chair, plane = samples[f"{CHAIR}-c1"], samples[f"{PLANE}-p1"]
    np.testing.assert_array_equal(chair.mesh.vertices[:4], TETRA_V)  # the file's vertices keep their ids
    record = carry_record(chair)
    # P of each keypoint (CHAIR_KEYPOINTS): three inside faces, one on vertex 0 itself
    expected = np.array([[0.6, 0.2, 0.2], [0.1, 0.8, 0.0], [0.0, 0.0, 0.0], [0.0, 0.9, 0.05]])
    assert np.abs(chair.mesh.vertices[record.vertices] - expected).max() <= 1e-9 * math.sqrt(chair.mesh.area)
    assert record.vertices.tolist() == [4, 5, 0, 6] and record.extra["inserted"] == 3 and record.duplicates == 0
    assert float(record.distances.max()) <= 1e-9 and sorted(chair.gt_points.tolist()) == [0, 4, 5, 6]
    assert chair.mesh.n_faces == 4 + 3 * 2 and chair.mesh.area == pytest.approx(TETRA_AREA, rel=1e-12)
    # the OBJ's keypoint (file face 1 in file order, not trimesh's regrouped one) lands at (0.8, 0, 0.1)
    np.testing.assert_allclose(plane.mesh.vertices[plane.gt_points[0]], [0.8, 0.0, 0.1], atol=1e-12)
    with pytest.raises(DatasetError, match=r"exact= takes true or false, got 'maybe'"):
        parse_dataset_ref("keypointnet[exact=maybe]")


def test_teethland_exact_inserts_the_nearest_surface_point(tmp_path):
    make_teethland(tmp_path, jaw="upper")
    (exact,) = load_samples("teethland[exact=true]", data_root=tmp_path)
    record = carry_record(exact)
    sphere = scan_mesh()
    n_scan = len(sphere.vertices)
    assert record.extra["inserted"] >= 1 and exact.mesh.n_vertices == n_scan + record.extra["inserted"]
    np.testing.assert_allclose(exact.mesh.vertices[:n_scan], sphere.vertices, atol=1e-6)
    with pytest.warns(UserWarning, match="already took"):
        (nearest_vertex,) = load_samples("teethland", data_root=tmp_path)
    # each landmark's carry distance is now its distance from the surface, never more than to a vertex
    assert (record.distances <= carry_record(nearest_vertex).distances + 1e-12).all()
