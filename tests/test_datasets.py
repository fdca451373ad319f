"""Every dataset layout, read from fixture folders the tests write themselves."""
from __future__ import annotations

import re

import numpy as np
import pytest
import trimesh

from shapes.catalog import load_samples
from shapes.errors import DatasetError
from shapes.heatmap import HeatmapParams, heatmap_from_points
from shapes.splits import stratified_split
from shapes.synthetic.dataset import load_synthetic
from tests.meshes import icosphere


def write_mesh(path, subdivisions=1):
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    path.parent.mkdir(parents=True, exist_ok=True)
    sphere.export(path)
    return len(sphere.vertices)


def make_chen(root, ids=(1, 2, 21), *, mesh_folder="Meshes", suffix=".off"):
    base = root / "SchellingData"
    for number in ids:
        n = write_mesh(base / mesh_folder / f"{number}{suffix}")
        (base / "Points").mkdir(parents=True, exist_ok=True)
        (base / "Points" / f"{number}.pid").write_text("0\n5\n")
        (base / "Distributions").mkdir(parents=True, exist_ok=True)
        values = np.zeros(n)
        values[[0, 5]] = [1.0, 0.5]
        (base / "Distributions" / f"{number}.val").write_text("\n".join(map(str, values)) + "\n")
    return base


@pytest.mark.parametrize("folder, suffix", [("Meshes", ".off"), ("Meshes_ply", ".ply")])
def test_chen2012_layout(tmp_path, folder, suffix):
    make_chen(tmp_path, mesh_folder=folder, suffix=suffix)
    samples = load_samples("schelling2012", data_root=tmp_path)
    assert [s.mesh_id for s in samples] == ["1", "2", "21"]
    assert [s.category for s in samples] == ["Human", "Human", "Cup"]
    assert samples[0].gt_points.tolist() == [0, 5]
    assert samples[0].gt_heatmap[0] == 1.0 and samples[0].gt_heatmap[5] == 0.5


def test_chen2012_root_can_be_schellingdata_itself(tmp_path):
    base = make_chen(tmp_path)
    assert len(load_samples("schelling2012", data_root=base)) == 3


def _unlink(path):
    path.unlink()


@pytest.mark.parametrize("damage, message", [
    (lambda base: _unlink(base / "Points" / "2.pid"), r"Points/2\.pid: missing ground-truth file"),
    (lambda base: (base / "Distributions" / "21.val").write_text("0.1\n0.2\n"),
     r"21\.val: 2 values but the mesh has 42 vertices"),
    (lambda base: (base / "Meshes" / "1.off").write_text(""), r"1\.off: file is empty"),
    (lambda base: (base / "Points" / "1.pid").write_text("0\n4000\n"), r"1\.pid: vertex index 4000 out of range"),
], ids=["missing-pid", "val-wrong-length", "empty-mesh-file", "pid-out-of-range"])
def test_chen2012_damaged_file_is_named(tmp_path, damage, message):
    damage(make_chen(tmp_path))
    with pytest.raises(DatasetError, match=message):
        load_samples("schelling2012", data_root=tmp_path)


def test_chen2012_no_meshes(tmp_path):
    (tmp_path / "Points").mkdir()
    with pytest.raises(DatasetError, match="no <id>.off or <id>.ply meshes"):
        load_samples("schelling2012", data_root=tmp_path)


def test_shrec07_bim_layout(tmp_path):
    for number in (1, 361, 381):
        write_mesh(tmp_path / "Meshes" / f"{number}.off")
    (tmp_path / "Corrs").mkdir()
    (tmp_path / "Corrs" / "1.vts").write_text("3 0.1 0.2 0.3\n7 0 0 0\n")
    (tmp_path / "Corrs" / "381.vts").write_text("2 0 0 0\n")
    (tmp_path / "Corrs" / "c1.info").write_text("head\nfoot\n")
    samples = load_samples("shrec07-bim", data_root=tmp_path)  # 361 (Vase) has no points
    assert [(s.mesh_id, s.category, s.gt_points.tolist()) for s in samples] == [
        ("1", "Human", [3, 7]), ("381", "Fourleg", [2])]


def test_shrec07_bim_empty_vts(tmp_path):
    write_mesh(tmp_path / "Meshes" / "5.off")
    (tmp_path / "Corrs").mkdir()
    (tmp_path / "Corrs" / "5.vts").write_text("\n")
    with pytest.raises(DatasetError, match=r"5\.vts: empty"):
        load_samples("shrec07-bim", data_root=tmp_path)


def test_mesh_folder(tmp_path):
    write_mesh(tmp_path / "a.obj")
    write_mesh(tmp_path / "b.stl")
    (tmp_path / "a.pid").write_text("1\n")
    samples = load_samples("folder", data_root=tmp_path)
    assert [s.mesh_id for s in samples] == ["a", "b"]
    assert samples[0].gt_points.tolist() == [1] and len(samples[1].gt_points) == 0


def test_unknown_dataset_suggests():
    with pytest.raises(DatasetError, match="did you mean synthetic"):
        load_samples("synthetc")


def test_dataset_refs_alias_options_and_records():
    from shapes.catalog import canonical_dataset, parse_dataset_ref, recorded_dataset

    assert parse_dataset_ref("synthetic") == ("synthetic-v3", {})
    assert parse_dataset_ref("synthetic-v2[pose=random, landmarks=extremities]") == (
        "synthetic-v2", {"pose": "random", "landmarks": "extremities"})
    assert canonical_dataset("synthetic[poses=v2,gt=rules]") == "synthetic-v3[gt=rules,poses=v2]"
    assert canonical_dataset("synthetic-v2[resolution=v1,pose=random]") == "synthetic-v2[pose=random,resolution=v1]"
    assert recorded_dataset("synthetic") == "synthetic-v1"  # what records said before v2
    assert recorded_dataset("synthetic-v2") == "synthetic-v2"
    for bad, message in (("synthetic-v2[pose=upside]", "pose='upside'"), ("synthetic[colour=red]", "unknown option"),
                         ("synthetic-v1[pose=random]", "only synthetic-v2, synthetic-v3 take options"),
                         ("synthetic[pose]", "expected key=value")):
        with pytest.raises(DatasetError, match=re.escape(message)):
            parse_dataset_ref(bad)


def test_real_dataset_needs_root():
    with pytest.raises(DatasetError, match="needs --data-root"):
        load_samples("schelling2012")


def test_synthetic_samples_and_cache(tmp_path):
    from bench.cache import GeometryCache

    cache = GeometryCache(tmp_path)
    for version in (1, 2):
        first = load_synthetic(n_shapes=4, seed=3, cache=cache, version=version)
        again = load_synthetic(n_shapes=4, seed=3, cache=cache, version=version)
        for a, b in zip(first, again, strict=True):
            assert a.mesh_id == b.mesh_id and a.mesh.content_hash == b.mesh.content_hash
            assert np.array_equal(a.gt_points, b.gt_points)
    assert cache.misses == 8 and cache.hits == 8
    posed = load_synthetic(n_shapes=1, seed=3, cache=cache, options={"pose": "random"})
    assert cache.misses == 9 and posed[0].mesh.content_hash != first[0].mesh.content_hash


def test_stratified_split_is_seeded_and_balanced():
    from shapes.sample import Sample

    mesh = icosphere(1)
    samples = [Sample(f"{c}{i}", c, mesh, [0]) for c in "abcd" for i in range(20)]
    split = stratified_split(samples, seed=0)
    assert len(split["test"]) == 12 and len(split["train"]) == 68
    assert {c: sum(s.category == c for s in split["test"]) for c in "abcd"} == dict.fromkeys("abcd", 3)
    again = stratified_split(list(reversed(samples)), seed=0)
    assert [s.mesh_id for s in again["test"]] == [s.mesh_id for s in split["test"]]
    assert [s.mesh_id for s in stratified_split(samples, seed=1)["test"]] != [s.mesh_id for s in split["test"]]


def test_heatmap_from_points_on_sphere():
    mesh = icosphere(3)
    heat = heatmap_from_points(mesh, np.array([0]))
    assert heat[0] == pytest.approx(1.0) and heat.min() >= 0 and heat.max() <= 1
    sigma = 0.03 * np.sqrt(mesh.area)
    from geometry.geodesic import GeodesicSolver

    dist = GeodesicSolver(mesh).from_source(0)
    np.testing.assert_allclose(heat, np.exp(-dist ** 2 / (2 * sigma ** 2)), rtol=1e-12)
    two = heatmap_from_points(mesh, np.array([0, 300]))
    np.testing.assert_allclose(two, np.maximum(heat, heatmap_from_points(mesh, np.array([300]))), rtol=1e-12)
    chen = heatmap_from_points(mesh, np.array([0, 300]), params=HeatmapParams(style="chen", sigma_factor=0.01))
    assert chen.max() == pytest.approx(1.0) and chen.min() == 0.0


def test_pid_values_must_be_integers_and_repeats_are_reported(tmp_path):
    write_mesh(tmp_path / "a.obj")
    (tmp_path / "a.pid").write_text("1\n1.5\n")
    with pytest.raises(DatasetError, match=r"a\.pid: line 2: '1\.5' is not a vertex index"):
        load_samples("folder", data_root=tmp_path)
    (tmp_path / "a.pid").write_text("1\n4.0\n1\n")
    with pytest.warns(UserWarning, match="1 ground-truth points repeat another one"):
        samples = load_samples("folder", data_root=tmp_path)
    assert samples[0].gt_points.tolist() == [1, 4]


def test_folder_meshes_sharing_a_stem_keep_apart(tmp_path):
    write_mesh(tmp_path / "g1.obj")
    write_mesh(tmp_path / "g1.off", subdivisions=2)
    (tmp_path / "g1.obj.pid").write_text("3\n")
    samples = load_samples("folder", data_root=tmp_path)
    assert [s.mesh_id for s in samples] == ["g1.obj", "g1.off"]
    assert samples[0].gt_points.tolist() == [3] and len(samples[1].gt_points) == 0
    assert samples[0].mesh.n_vertices != samples[1].mesh.n_vertices
    (tmp_path / "g1.pid").write_text("3\n")
    with pytest.raises(DatasetError, match="ambiguous"):
        load_samples("folder", data_root=tmp_path)
