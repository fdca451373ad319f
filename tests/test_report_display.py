"""The report's display meshes (reports/display.py): bounded in faces, points on the drawn
surface, cached in the run folder and reused by a second report, rebuilt when a cache file is
damaged or the mesh changed; and the datasets' `mesh_ids` selection the report loads through.
"""
from __future__ import annotations

import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

from bench.store import DamagedFileWarning
from geometry.mesh import Mesh
from reports import display
from reports.display import DisplayMeshes, display_mesh, shown_mesh
from shapes.poor_meshes import real_size
from tests.runs import tiny_run

BUDGET = 1500


@pytest.fixture(scope="module")
def big():
    """A real-size-like mesh of about 12k faces with long thin triangles, and 6 GT vertices."""
    return real_size(target_faces=12_000)


def _distance_to_surface(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    import igl

    squared, _, _ = igl.point_mesh_squared_distance(np.ascontiguousarray(points, np.float64),
                                                    np.ascontiguousarray(vertices, np.float64),
                                                    np.ascontiguousarray(faces, np.int64))
    return np.sqrt(squared)


@pytest.mark.parametrize("budget", [BUDGET, 3000, 401])
def test_display_mesh_has_at_most_the_budget_and_points_sit_on_it(big, budget):
    mesh = big.mesh
    shown = shown_mesh(mesh, budget)
    assert not shown.whole and 0 < shown.n_faces <= budget
    assert shown.faces.max() < len(shown.vertices)
    assert shown.origin.shape == (len(shown.vertices),) and shown.origin.max() < mesh.n_vertices
    diagonal = mesh.bbox_diagonal
    # every display vertex shows an original vertex near it
    assert np.linalg.norm(shown.vertices - mesh.vertices[shown.origin], axis=1).max() < 0.05 * diagonal
    ids = np.concatenate([big.gt_points, np.arange(0, mesh.n_vertices, 97)])
    points = shown.surface_points(mesh, ids)
    assert points.shape == (len(ids), 3)
    assert _distance_to_surface(points, shown.vertices, shown.faces).max() < 1e-9 * diagonal
    # ... and near the vertex it stands for
    assert np.linalg.norm(points - mesh.vertices[ids], axis=1).max() < 0.02 * diagonal
    np.testing.assert_array_equal(shown.field(np.arange(mesh.n_vertices)), shown.origin)


def test_a_mesh_within_the_budget_is_shown_whole(big):
    shown = shown_mesh(big.mesh, big.mesh.n_faces)
    assert shown.whole and np.array_equal(shown.faces, big.mesh.faces)
    np.testing.assert_array_equal(shown.surface_points(big.mesh, big.gt_points), big.mesh.vertices[big.gt_points])
    assert shown_mesh(big.mesh, None).whole
    assert display_mesh(big.mesh, big.mesh.n_faces)[1] is big.mesh.faces


def test_the_cache_is_reused_and_equal(big, tmp_path):
    first = DisplayMeshes(tmp_path)
    made = first.get(big.mesh_id, big.mesh, BUDGET)
    assert (first.made, first.reused) == (1, 0)
    assert first.get(big.mesh_id, big.mesh, BUDGET) is made  # in memory the second time
    assert first.path(big.mesh_id, BUDGET).is_file()
    again = DisplayMeshes(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read = again.get(big.mesh_id, big.mesh, BUDGET)
    assert (again.made, again.reused) == (0, 1)
    for name in ("vertices", "faces", "origin"):
        np.testing.assert_array_equal(getattr(read, name), getattr(made, name))
    # another budget is another entry
    other = again.get(big.mesh_id, big.mesh, 600)
    assert other.n_faces <= 600 and again.made == 1 and again.path(big.mesh_id, 600).is_file()
    # without the cache nothing is read or written
    off = DisplayMeshes(tmp_path / "off", cache=False)
    off.get(big.mesh_id, big.mesh, BUDGET)
    assert off.made == 1 and not (tmp_path / "off").exists()


def _rewrite(path: Path, **arrays) -> None:
    with np.load(path) as stored:
        content = {name: stored[name] for name in stored.files}
    content.update(arrays)
    np.savez(path, **content)


def _damage_truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def _damage_flip(path: Path) -> None:
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as archive:
        info = archive.getinfo("faces.npy")
    middle = info.header_offset + 30 + len(info.filename) + info.compress_size // 2
    data[middle] ^= 0xFF
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("damage", [
    _damage_truncate,
    _damage_flip,
    lambda p: p.write_bytes(b"not an npz file"),
    lambda p: _rewrite(p, faces=np.full((10, 3), 10**6, np.int64)),  # ids out of range
    lambda p: _rewrite(p, faces=np.zeros((BUDGET + 1, 3), np.int64)),  # above the budget
    lambda p: _rewrite(p, origin=np.zeros(3, np.int64)),  # not one id per display vertex
    lambda p: _rewrite(p, vertices=np.full((2000, 3), np.nan)),
], ids=["truncated", "bit-flip", "junk", "faces-out-of-range", "over-budget", "origin-shape", "nan"])
def test_a_damaged_cache_file_is_named_and_rebuilt(big, tmp_path, damage):
    made = DisplayMeshes(tmp_path).get(big.mesh_id, big.mesh, BUDGET)
    path = DisplayMeshes(tmp_path).path(big.mesh_id, BUDGET)
    damage(path)
    again = DisplayMeshes(tmp_path)
    with pytest.warns(DamagedFileWarning, match="damaged display mesh"):
        rebuilt = again.get(big.mesh_id, big.mesh, BUDGET)
    assert (again.made, again.reused) == (1, 0)
    np.testing.assert_array_equal(rebuilt.faces, made.faces)
    third = DisplayMeshes(tmp_path)  # the rebuilt file is whole again
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        third.get(big.mesh_id, big.mesh, BUDGET)
    assert third.reused == 1


def test_a_changed_mesh_is_rebuilt_quietly(big, tmp_path):
    DisplayMeshes(tmp_path).get(big.mesh_id, big.mesh, BUDGET)
    moved = Mesh(big.mesh.vertices * 2.0 + 1.0, big.mesh.faces, name=big.mesh.name)
    again = DisplayMeshes(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        shown = again.get(big.mesh_id, moved, BUDGET)
    assert (again.made, again.reused) == (1, 0)
    assert _distance_to_surface(shown.surface_points(moved, big.gt_points), shown.vertices, shown.faces).max() < 1e-9
    assert np.linalg.norm(shown.vertices - moved.vertices[shown.origin], axis=1).max() < 0.05 * moved.bbox_diagonal
    third = DisplayMeshes(tmp_path)
    third.get(big.mesh_id, moved, BUDGET)
    assert third.reused == 1  # the entry now holds the changed mesh's display


# ----------------------------------------------------------------------------- in a report
@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    return tiny_run(tmp_path_factory.mktemp("display"), "random,curvature")


def test_a_second_report_reuses_every_display_mesh(run_dir, monkeypatch):
    from reports.report import write_report
    from reports.tables import report_data

    budget = 400  # the synthetic-v1 meshes are larger: every test mesh is simplified
    cache = run_dir.parent / "cache"
    made = []
    simplify = display.display_mesh
    monkeypatch.setattr(display, "display_mesh", lambda mesh, n: made.append(n) or simplify(mesh, n))
    write_report(run_dir, cache_dir=cache, display_faces=budget, figure_faces=budget)
    n_test = report_data(run_dir).results["mesh_id"].nunique()
    assert len(made) == n_test  # once per mesh: the figure and the page share it
    files = sorted((run_dir / "display").glob(f"*.f{budget}.npz"))
    assert len(files) == n_test
    stamps = [f.stat().st_mtime_ns for f in files]
    made.clear()
    with warnings.catch_warnings():
        warnings.simplefilter("error", DamagedFileWarning)
        write_report(run_dir, cache_dir=cache, display_faces=budget, figure_faces=budget)
    assert made == [] and [f.stat().st_mtime_ns for f in files] == stamps
    assert (run_dir / "report" / "saliency_grid.png").stat().st_size > 10_000
    # a damaged entry is rebuilt by the next report, the others are reused
    files[0].write_bytes(b"damaged")
    with pytest.warns(DamagedFileWarning, match=files[0].name):
        write_report(run_dir, cache_dir=cache, display_faces=budget, figure_faces=budget)
    assert made == [budget]


def test_the_page_markers_sit_on_the_shown_surface(run_dir):
    """Payload markers: the point of the shown surface nearest each GT vertex, lifted along the
    vertex's normal."""
    from reports.display import RunMeshes
    from reports.html_payload import MARKER_LIFT, mesh_payload
    from reports.tables import report_data

    data = report_data(run_dir)
    mesh_id = sorted(set(data.results["mesh_id"].astype(str)))[0]
    meshes = RunMeshes(data, cache_dir=run_dir.parent / "cache")
    sample = meshes.samples([mesh_id])[mesh_id]
    shown = meshes.display(mesh_id, sample.mesh, 400)
    entry = mesh_payload(sample, {}, {}, {}, 400, shown)
    assert entry["display_faces"] == shown.n_faces <= 400
    lift = MARKER_LIFT * sample.mesh.bbox_diagonal * sample.mesh.vertex_normals[sample.gt_points]
    markers = np.asarray(entry["gt"])
    assert markers.shape == (len(sample.gt_points), 3)
    assert _distance_to_surface(markers - lift, shown.vertices, shown.faces).max() < 1e-4  # 5 decimals


def test_a_dataset_folder_reads_only_the_meshes_asked_for(tmp_path, big):
    import trimesh

    from shapes.catalog import load_samples

    for name in ("a", "b"):
        trimesh.Trimesh(big.mesh.vertices, big.mesh.faces, process=False).export(tmp_path / f"{name}.ply")
    (tmp_path / "a.pid").write_text("\n".join(str(i) for i in big.gt_points) + "\n")
    (tmp_path / "c.ply").write_bytes(b"not a mesh")  # reading it would fail
    with pytest.raises(Exception, match="c.ply"):
        load_samples("folder", data_root=tmp_path)
    only = load_samples("folder", data_root=tmp_path, mesh_ids=["a", "missing"])
    assert [s.mesh_id for s in only] == ["a"] and len(only[0].gt_points) == len(big.gt_points)
    every = [s.mesh_id for s in load_samples("synthetic-v1", n_shapes=6)]
    assert [s.mesh_id for s in load_samples("synthetic-v1", n_shapes=6, mesh_ids={every[2], "missing"})] == [every[2]]
