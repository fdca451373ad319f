"""The Python API (`from bench import ...`) against the command line's own results."""
from __future__ import annotations

import json
import shlex
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
import trimesh

from bench import MethodLoadError, load_run, paired_difference, predict, score
from bench.cli import main
from geometry.mesh import Mesh
from tests.meshes import REPO, noisy_ellipsoid
from tests.runs import TINY

METHODS = "random,curvature,centroid"


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("api")
    out = tmp / "run"
    assert main(["run", "--methods", METHODS, *TINY, "--out", str(out), "--cache-dir", str(tmp / "cache")]) == 0
    return out


@pytest.fixture(scope="module")
def test_samples(small_run):
    return load_run(small_run).test_samples(cache_dir=small_run.parent / "cache")


def _readme_blocks() -> tuple[str, str]:
    """The bench command and the Python code of the README's "Python API" section."""
    section = (REPO / "README.md").read_text().split("## Python API", 1)[1].split("\n## ", 1)[0]
    command = section.split("```bash\n", 1)[1].split("```", 1)[0].strip()
    code = section.split("```python\n", 1)[1].split("```", 1)[0]
    return command, code


def test_the_readme_example_runs(tmp_path, monkeypatch, capsys):
    command, code = _readme_blocks()
    argv = shlex.split(command)
    assert argv[0] == "bench"
    monkeypatch.chdir(tmp_path)
    assert main([*argv[1:], "--cache-dir", str(tmp_path / "cache")]) == 0
    namespace: dict = {}
    exec(compile(code, "README.md (Python API)", "exec"), namespace)
    out = capsys.readouterr().out
    assert "F1" in out and "curvature - centroid" in out
    # the example's numbers are the run's: the rescored test mesh is its results.csv row
    run, mesh = namespace["run"], namespace["mesh"]
    rows = run.results[(run.results["method"] == "curvature") & (run.results["mesh_id"] == mesh.mesh_id)
                       & (run.results["metric"] == "f1")]
    assert namespace["again"].f1 == float(rows["value"].iloc[0])
    assert namespace["prediction"].saliency.shape == (len(namespace["bumpy"].vertices),)


def test_load_run_reads_results_config_and_provenance(small_run):
    run = load_run(small_run)
    record = json.loads((small_run / "run.json").read_text())
    assert run.methods == METHODS.split(",")
    assert run.config == record["config"] and run.provenance == record["provenance"]
    assert run.provenance["git"]["commit"] == record["provenance"]["git"]["commit"]
    table = pd.read_csv(small_run / "results.csv", dtype={"mesh_id": str, "category": str})
    pd.testing.assert_frame_equal(run.results, table)
    for method in run.methods:
        chosen = record["units"][f"{method}__seed0"]["extraction"]
        assert run.extraction(method) == (chosen["top_percent"], chosen["min_separation"])
    assert [s.mesh_id for s in load_run(small_run).test_samples(cache_dir=small_run.parent / "cache")] \
        == record["split"]["test_ids"]


def test_load_run_names_a_missing_folder_or_record(tmp_path):
    with pytest.raises(ValueError, match="no such run folder") as missing:
        load_run(tmp_path / "nowhere")
    assert str(tmp_path / "nowhere") in str(missing.value) and len(str(missing.value).splitlines()) == 1
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="run.json: missing"):
        load_run(tmp_path / "empty")


@pytest.mark.parametrize("method", ["curvature", "random"])
def test_score_of_a_stored_map_is_its_results_csv_rows(small_run, test_samples, method):
    run = load_run(small_run)
    t, d = run.extraction(method)
    for sample in test_samples:
        result = score(sample, saliency=run.saliency(method, sample.mesh_id), top_percent=t, min_separation=d,
                       run=run)
        rows = run.results[(run.results["method"] == method) & (run.results["mesh_id"] == sample.mesh_id)]
        assert result.metrics == dict(zip(rows["metric"], rows["value"].astype(float), strict=True))
        unit = json.loads((small_run / "units" / f"{method}__seed0.json").read_text())
        assert result.points.tolist() == unit["predicted_points"][sample.mesh_id]
        assert (result.top_percent, result.min_separation) == (t, d)


def test_score_of_given_points_matches_the_detection_rows(small_run, test_samples):
    run = load_run(small_run)
    unit = json.loads((small_run / "units" / "curvature__seed0.json").read_text())
    for sample in test_samples:
        result = score(sample.mesh, sample.gt_points, points=unit["predicted_points"][sample.mesh_id], run=run)
        rows = run.results[(run.results["method"] == "curvature") & (run.results["mesh_id"] == sample.mesh_id)]
        stored = dict(zip(rows["metric"], rows["value"].astype(float), strict=True))
        assert (result.f1, result.tpr, result.fdr, result.tp) == (stored["f1"], stored["tpr"], stored["fdr"],
                                                                   stored["tp"])
        assert result.mde == stored.get("mde") and result.top_percent is None


def _ball_soup(tmp_path):
    """A noisy ellipsoid (no symmetry, so no ties) written as a triangle soup: every face has its own
    three vertices."""
    ellipsoid = noisy_ellipsoid(3)
    ball = trimesh.Trimesh(ellipsoid.vertices, ellipsoid.faces, process=False)
    soup = np.asarray(ball.vertices)[np.asarray(ball.faces).reshape(-1)]  # (3F, 3)
    path = tmp_path / "soup.obj"
    path.write_text("".join(f"v {float(x)!r} {float(y)!r} {float(z)!r}\n" for x, y, z in soup)
                    + "".join(f"f {3 * i + 1} {3 * i + 2} {3 * i + 3}\n" for i in range(len(ball.faces))))
    return ball, soup, path


def test_predict_gives_what_bench_predict_prints(tmp_path, capsys):
    ball, soup, path = _ball_soup(tmp_path)
    with pytest.warns(Warning, match="repaired on load"):
        assert main(["predict", str(path), "--method", "curvature", "--json"]) == 0
        printed = json.loads(capsys.readouterr().out)
        prediction = predict("curvature", path)
    assert prediction.points.tolist() == [p["vertex"] for p in printed["points"]] and len(prediction.points)
    assert prediction.saliency.shape == (len(soup),) and prediction.repairs == printed["repairs"]
    np.testing.assert_array_equal(prediction.xyz, [p["xyz"] for p in printed["points"]])
    np.testing.assert_allclose(soup[prediction.points], prediction.xyz, atol=1e-12)  # ids of the file
    assert (prediction.top_percent, prediction.min_separation) == (printed["top_percent"], printed["min_separation"])
    # the same geometry as a trimesh, a Mesh and a soup trimesh: one answer, each in its own vertex ids
    clean = predict("curvature", ball)
    assert clean.points.tolist() == predict("curvature", Mesh(ball.vertices, ball.faces)).points.tolist()
    np.testing.assert_allclose(ball.vertices[clean.points], prediction.xyz, atol=1e-12)
    soup_mesh = trimesh.Trimesh(soup, np.arange(len(soup)).reshape(-1, 3), process=False)
    assert predict("curvature", soup_mesh).points.tolist() == prediction.points.tolist()


def test_predict_with_a_run_uses_its_tuned_extraction(small_run, tmp_path, capsys):
    ellipsoid = noisy_ellipsoid(3)
    ball = trimesh.Trimesh(ellipsoid.vertices, ellipsoid.faces, process=False)
    path = tmp_path / "ball.obj"
    ball.export(path)
    run = load_run(small_run)
    prediction = predict("curvature", ball, run=small_run)
    assert (prediction.top_percent, prediction.min_separation) == run.extraction("curvature")
    assert main(["predict", str(path), "--method", "curvature", "--run", str(small_run), "--json"]) == 0
    assert [p["vertex"] for p in json.loads(capsys.readouterr().out)["points"]] == prediction.points.tolist()
    explicit = predict("curvature", ball, run=run, top_percent=10, min_separation=0.05)
    assert (explicit.top_percent, explicit.min_separation) == (10, 0.05)
    assert len(explicit.points) > len(prediction.points)


def test_score_reads_ids_and_maps_of_the_mesh_as_given(tmp_path):
    """Scoring the soup's map and GT in the soup's ids equals scoring the clean ball in its ids."""
    ball, soup, path = _ball_soup(tmp_path)
    with pytest.warns(Warning, match="repaired on load"):
        on_file = predict("curvature", path)
    on_ball = predict("curvature", ball)
    gt_ball = np.array([*on_ball.points[:3], 300])  # three hits and a miss
    gt_soup = np.array([int(np.flatnonzero(np.all(np.isclose(soup, ball.vertices[v], atol=1e-12), axis=1))[-1])
                        for v in gt_ball])  # the last copy of each, not the one the merge keeps
    with pytest.warns(Warning, match="repaired on load"):
        a = score(path, gt_soup, saliency=on_file.saliency)
    b = score(ball, gt_ball, saliency=on_ball.saliency)
    assert a.metrics == pytest.approx(b.metrics, abs=1e-12) and a.n_gt == 4 and a.tp == 3
    np.testing.assert_allclose(soup[a.points], ball.vertices[b.points], atol=1e-12)


def test_paired_difference_is_the_reports_and_the_hand_computed_one(small_run):
    pair = paired_difference(small_run, "curvature", "centroid")
    rows = pd.read_csv(small_run / "results.csv", dtype={"mesh_id": str})
    f1 = rows[rows["metric"] == "f1"].pivot_table(index="mesh_id", columns="method", values="value")
    assert pair.mean_diff == pytest.approx((f1["curvature"] - f1["centroid"]).mean(), abs=1e-12)
    assert pair.n_meshes == len(f1) and pair.ci_low <= pair.mean_diff <= pair.ci_high
    summary = json.loads((small_run / "summary.json").read_text())
    stored = next(p for p in summary["paired_differences"]
                  if (p["reference"], p["method"]) == ("curvature", "centroid"))
    assert (stored["mean_diff"], stored["ci_low"], stored["ci_high"]) == (pair.mean_diff, pair.ci_low, pair.ci_high)
    reverse = paired_difference(load_run(small_run), "centroid", "curvature")
    assert reverse.mean_diff == pytest.approx(-pair.mean_diff, abs=1e-12)
    tpr = paired_difference(small_run, "curvature", "random", metric="tpr")
    assert tpr.mean_diff == pytest.approx((rows[rows["metric"] == "tpr"].pivot_table(
        index="mesh_id", columns="method", values="value").pipe(lambda t: t["curvature"] - t["random"])).mean())


def test_bad_input_is_a_one_line_value_error(small_run, tmp_path):
    ball = trimesh.creation.icosphere(2)
    cases = [(lambda: predict("curvture", ball), "did you mean curvature"),
             (lambda: predict("schellingformer", ball), "is learned"),
             (lambda: predict("curvature", ball, checkpoint=tmp_path / "none.pt"), "takes no checkpoint"),
             (lambda: predict("curvature", "no/such/mesh.obj"), "does not exist"),
             (lambda: predict("curvature", [1, 2, 3]), "expected a trimesh.Trimesh"),
             (lambda: predict("curvature", ball, run=small_run, seed=3), "no finished unit curvature__seed3"),
             (lambda: score(ball, [0, 1], saliency=np.ones(5)), "expected shape (162,)"),
             (lambda: score(ball, [0, 1]), "exactly one of"),
             (lambda: score(ball, [0, 1], points=[0], saliency=np.ones(162)), "exactly one of"),
             (lambda: score(ball, [0, 999], points=[0]), "out of range"),
             (lambda: score(ball, None, points=[0]), "gt_points is needed"),
             (lambda: paired_difference(small_run, "curvature", "msg"), "no clean test rows of 'f1' for 'msg'")]
    for call, message in cases:
        with pytest.raises(ValueError) as error:
            call()
        assert message in str(error.value) and len(str(error.value).splitlines()) == 1, str(error.value)
    assert issubclass(MethodLoadError, ValueError)


def test_importing_bench_loads_neither_torch_nor_pandas():
    code = "import sys, bench; print(sorted(m for m in ('torch', 'pandas', 'trimesh') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO).stdout
    assert out.strip() == "[]"


def test_a_learned_method_predicts_from_the_run_that_trained_it(tmp_path):
    pytest.importorskip("torch")
    out = tmp_path / "learned"
    assert main(["run", "--methods", "pointnet2", *TINY, "--profile", "tiny", "--jobs", "1", "--out", str(out),
                 "--cache-dir", str(tmp_path / "cache")]) == 0
    run = load_run(out)
    unit = json.loads((out / "units" / "pointnet2__seed0.json").read_text())
    sample = run.test_samples(cache_dir=tmp_path / "cache")[0]
    prediction = predict("pointnet2", sample, run=run, device="cpu")  # its best.pt, tuned (t, d), metric
    np.testing.assert_array_equal(prediction.saliency, run.saliency("pointnet2", sample.mesh_id))
    assert prediction.points.tolist() == unit["predicted_points"][sample.mesh_id]
    with pytest.raises(MethodLoadError, match="is learned"):
        predict("pointnet2", sample)  # no run, no checkpoint
