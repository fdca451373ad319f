"""`bench evaluate` (predictions made elsewhere) and `bench export`: round trips and every
validation error, on a tiny run."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pytest

from bench.cli import main
from tests.runs import TINY


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("external")
    out, cache = tmp / "run", str(tmp / "cache")
    assert main(["run", "--methods", "random,curvature", *TINY, "--out", str(out), "--cache-dir", cache]) == 0
    saliency, points = tmp / "saliency", tmp / "points"
    assert main(["export", str(out), "--method", "curvature", "--to", str(saliency)]) == 0
    assert main(["export", str(out), "--method", "curvature", "--to", str(points), "--kind", "points"]) == 0
    return out, cache, saliency, points


def _rows(run, method):
    rows = pd.read_csv(run / "results.csv")
    return rows[rows["method"] == method].drop(columns="method").reset_index(drop=True)


def test_export_then_evaluate_reproduces_a_built_in_unit_exactly(tiny, tmp_path):
    out, cache, saliency, _ = tiny
    run = tmp_path / "run"
    shutil.copytree(out, run)
    assert main(["evaluate", "--predictions", str(saliency), "--name", "mine", "--out", str(run),
                 "--cache-dir", cache]) == 0
    pd.testing.assert_frame_equal(_rows(run, "mine"), _rows(run, "curvature"))
    info = json.loads((run / "run.json").read_text())
    assert info["unit_order"][-1] == "mine__seed0"
    assert info["units"]["mine__seed0"]["method_config"]["external"] is True
    assert main(["report", str(run), "--cache-dir", cache]) == 0
    assert "mine" in (run / "report" / "report.md").read_text()


def test_points_are_scored_as_given(tiny, tmp_path):
    out, cache, _, points = tiny
    run = tmp_path / "run"
    shutil.copytree(out, run)
    assert main(["evaluate", "--predictions", str(points), "--name", "pts", "--kind", "points", "--out", str(run),
                 "--cache-dir", cache]) == 0
    mine, theirs = _rows(run, "pts"), _rows(run, "curvature")
    cols = ["mesh_id", "metric", "value"]
    # points carry no map: every score but the map's agreement with the GT distribution
    from_map = theirs["metric"].str.startswith("saliency_")
    assert from_map.any() and not mine["metric"].str.startswith("saliency_").any()
    pd.testing.assert_frame_equal(mine[cols].reset_index(drop=True), theirs[~from_map][cols].reset_index(drop=True))
    assert mine["top_percent"].isna().all()


def test_positions_snap_to_the_nearest_vertex_and_report_the_distance(tiny, tmp_path):
    from bench.cache import GeometryCache
    from shapes.catalog import load_samples

    out, cache, _, points = tiny
    samples = {s.mesh_id: s for s in load_samples("synthetic-v1", n_shapes=12, cache=GeometryCache(cache))}
    xyz = tmp_path / "xyz"
    xyz.mkdir()
    for path in points.glob("*.txt"):
        ids = np.loadtxt(path, dtype=np.int64, ndmin=1)
        positions = samples[path.stem].mesh.vertices[ids] + 1e-4  # a little off each vertex
        np.savetxt(xyz / path.name, positions)
    run = tmp_path / "new"
    assert main(["evaluate", "--predictions", str(xyz), "--name", "xyz", "--kind", "points", "--out", str(run),
                 *TINY[:4], "--cache-dir", cache]) == 0  # a new run folder on the same dataset
    record = json.loads((run / "units" / "xyz__seed0.json").read_text())
    assert 0 < record["method_config"]["snap_max"] < 1e-3
    base = _rows(out, "curvature")
    base = base[~base["metric"].str.startswith("saliency_")].reset_index(drop=True)  # points carry no map
    pd.testing.assert_frame_equal(_rows(run, "xyz")[["mesh_id", "metric", "value"]],
                                  base[["mesh_id", "metric", "value"]])


def _broken(source, tmp_path, damage):
    target = tmp_path / damage
    shutil.copytree(source, target)
    files = sorted(target.iterdir())
    first = files[0]
    if damage == "count":
        np.save(first, np.load(first)[:-1])
    elif damage == "nan":
        values = np.load(first)
        values[3] = np.nan
        np.save(first, values)
    elif damage == "unknown":
        np.save(target / "no-such-mesh.npy", np.zeros(3))
    elif damage == "missing":
        first.unlink()
    elif damage == "unreadable":
        first.write_bytes(b"\x93NUMPY garbage")
    elif damage == "range":
        (target / first.name).write_text("0\n99999999\n")
    elif damage == "duplicate":
        (target / first.name).write_text("5\n7\n5\n")
    elif damage == "fraction":
        (target / first.name).write_text("5.5\n")
    elif damage == "clash":
        np.savetxt(target / f"{first.stem}.txt", np.load(first))
    return target, first.name


@pytest.mark.parametrize("damage, kind, needle", [
    ("count", "saliency", "values of shape"),
    ("nan", "saliency", "NaN or infinite"),
    ("unknown", "saliency", "'no-such-mesh' is not in the dataset"),
    ("missing", "saliency", "no file for 1 of the"),
    ("unreadable", "saliency", "unreadable"),
    ("range", "points", "out of range"),
    ("duplicate", "points", "vertex 5 appears 2 times"),
    ("fraction", "points", "must be integers"),
    ("clash", "saliency", "holds the same mesh id"),
])
def test_bad_prediction_files_are_one_line_and_write_nothing(tiny, tmp_path, capsys, damage, kind, needle):
    out, cache, saliency, points = tiny
    folder, name = _broken(saliency if kind == "saliency" else points, tmp_path, damage)
    run = tmp_path / "run"
    shutil.copytree(out, run)
    before = sorted(p.relative_to(run) for p in run.rglob("*"))
    code = main(["evaluate", "--predictions", str(folder), "--name", "bad", "--kind", kind, "--out", str(run),
                 "--cache-dir", cache])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and needle in err[-1], err
    assert err[-1].startswith("bench: error: ")
    assert str(folder) in err[-1]
    assert sorted(p.relative_to(run) for p in run.rglob("*")) == before  # nothing half-written


def test_a_name_of_a_built_in_method_or_a_changed_folder_is_refused(tiny, tmp_path, capsys):
    out, cache, saliency, _ = tiny
    run = tmp_path / "run"
    shutil.copytree(out, run)
    assert main(["evaluate", "--predictions", str(saliency), "--name", "curvature", "--out", str(run),
                 "--cache-dir", cache]) == 2
    assert "not a built-in method" in capsys.readouterr().err
    assert main(["evaluate", "--predictions", str(saliency), "--name", "mine", "--out", str(run),
                 "--cache-dir", cache]) == 0
    changed = tmp_path / "changed"
    shutil.copytree(saliency, changed)
    first = sorted(changed.iterdir())[0]
    np.save(first, np.load(first) * 2 + 1)
    assert main(["evaluate", "--predictions", str(changed), "--name", "mine", "--out", str(run),
                 "--cache-dir", cache]) == 2
    assert "already holds mine from other files" in capsys.readouterr().err


def test_exported_meshes_keep_the_vertex_order(tiny, tmp_path):
    import trimesh

    from bench.cache import GeometryCache
    from shapes.catalog import load_samples

    out, cache, saliency, _ = tiny
    assert main(["export", str(out), "--kind", "meshes", "--to", str(tmp_path / "meshes"), "--cache-dir", cache]) == 0
    samples = {s.mesh_id: s for s in load_samples("synthetic-v1", n_shapes=12, cache=GeometryCache(cache))}
    files = sorted((tmp_path / "meshes").glob("*.obj"))
    assert {f.stem for f in files} == {f.stem for f in saliency.iterdir()}
    for path in files:
        mesh = trimesh.load(path, process=False)
        np.testing.assert_array_equal(mesh.faces, samples[path.stem].mesh.faces)
        np.testing.assert_allclose(mesh.vertices, samples[path.stem].mesh.vertices, rtol=0, atol=1e-15)


def test_files_of_a_smaller_synthetic_set_get_the_size_to_pass(tmp_path):
    from bench.external import _size_hint

    files = {f"star-{i:04d}": None for i in range(30)}
    assert _size_hint(files, ["cup-0031", "star-0397"]) == (
        "; your files name synthetic shapes 0..29: pass --n-shapes 30 (and the data seed they were made with)")
    assert _size_hint(files, ["cup-0012", "star-0397"]) == ""  # one missing inside the range: a real gap
    assert _size_hint({"bunny": None}, ["cow"]) == ""  # not synthetic ids
