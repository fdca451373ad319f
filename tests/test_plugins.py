"""Methods from outside the tree (`methods.plugins`): the example package of
tests/fixtures/example_plugin (a classical method, a learned one under the shared trainer and
one that fails on import), pip-installed into a temporary folder, listed by `bench ls`, scored by
`bench run`, checked by `methods.checks.check_method`; a changed plugin is computed again."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.runs import TINY

EXAMPLE = Path(__file__).parent / "fixtures" / "example_plugin"
BENCH = [sys.executable, "-c", "from bench.cli import entry; entry()"]


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """The example plugin installed with pip (no index, no build isolation) into a folder that
    the commands below put on PYTHONPATH: the test environment itself is left as it was."""
    target = tmp_path_factory.mktemp("plugins") / "site"
    build = tmp_path_factory.mktemp("plugin_source") / "example_plugin"
    import shutil

    shutil.copytree(EXAMPLE, build)  # pip builds in the source folder: keep the fixture clean
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-index",
                    "--no-build-isolation", "--target", str(target), str(build)], check=True)
    return target


def _env(site: Path) -> dict:
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]),
            "SCHELLING_PROGRESS": "0"}


def _run(site: Path, *args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([*BENCH, *args], env=_env(site), capture_output=True, text=True, cwd=cwd)


def test_bench_ls_lists_the_plugins_with_their_distribution_and_names_the_broken_one(installed):
    listing = _run(installed, "ls")
    assert listing.returncode == 0, listing.stderr
    lines = listing.stdout.splitlines()
    height = next(line for line in lines if line.strip().startswith("height "))
    assert "[classical, not in 'all'] (plugin: schelling-example-plugin 0.1.0)" in height
    assert any(line.strip().startswith("point-mlp ") and "[learned, not in 'all']" in line for line in lines)
    broken = [line for line in lines if "broken-import" in line]
    assert len(broken) == 1 and "does not load: ImportError: example_plugin.broken needs a library" in broken[0]
    assert sum("broken-import" in line for line in listing.stderr.splitlines()) == 1  # one warning line
    assert any(line.strip().startswith("curvature ") for line in lines)  # the built-ins still there
    tops = next(line for line in lines if line.strip().startswith("tops "))
    assert "Meshes of a folder, each with its highest vertex" in tops and "(plugin: schelling-example-plugin" in tops


@pytest.mark.slow
def test_a_dataset_plugin_is_scored_like_a_built_in_dataset(installed, tmp_path):
    import trimesh

    data = tmp_path / "blobs"
    data.mkdir()
    for k in range(12):
        sphere = trimesh.creation.icosphere(subdivisions=2)
        bumps = np.random.default_rng(k).normal(scale=0.05, size=(len(sphere.vertices), 1))
        trimesh.Trimesh(sphere.vertices * (1 + bumps), sphere.faces).export(data / f"blob{k:02d}.off")
    run = _run(installed, "run", "--methods", "curvature,centroid", "--dataset", "tops", "--data-root", str(data),
               "--out", str(tmp_path / "run"), "--cache-dir", str(tmp_path / "cache"))
    assert run.returncode == 0, run.stderr[-2000:]
    record = json.loads((tmp_path / "run" / "run.json").read_text())
    assert record["config"]["dataset"] == "tops" and set(record["units"]) == {"curvature__seed0", "centroid__seed0"}


def test_all_plus_plugins_adds_the_installed_ones_and_all_stays_the_papers(installed):
    code = ("from methods.registry import resolve_method_list as r; import json; "
            "print(json.dumps([r('all'), r('all+plugins'), r('plugins')]))")
    out = subprocess.run([sys.executable, "-c", code], env=_env(installed), capture_output=True, text=True)
    plain, with_plugins, plugins_only = json.loads(out.stdout.splitlines()[-1])
    assert "height" not in plain and with_plugins == [*plain, "height", "point-mlp"]
    assert plugins_only == ["height", "point-mlp"]


@pytest.mark.slow
def test_bench_run_scores_plugins_by_name_and_reference_and_recomputes_a_changed_one(installed, tmp_path):
    methods = "height,point-mlp,example_plugin.height:Height[power=2],curvature"
    args = ["run", "--methods", methods, *TINY, "--profile", "tiny", "--option", "point-mlp.epochs=2",
            "--out", str(tmp_path / "run"), "--cache-dir", str(tmp_path / "cache")]
    first = _run(installed, *args)
    assert first.returncode == 0, first.stderr[-2000:]
    record = json.loads((tmp_path / "run" / "run.json").read_text())
    assert set(record["units"]) == {"height__seed0", "point-mlp__seed0", "curvature__seed0",
                                    "example_plugin.height:Height[power=2]__seed0"}
    identity = record["units"]["height__seed0"]["plugin"]
    assert identity["distribution"] == "schelling-example-plugin" and identity["version"] == "0.1.0"
    assert len(identity["source_sha256"]) == 64 and "plugin" not in record["units"]["curvature__seed0"]
    assert record["units"]["point-mlp__seed0"]["training"]["steps"] > 0
    rows = (tmp_path / "run" / "results.csv").read_text()
    assert "\nheight," in rows and "\npoint-mlp," in rows

    again = _run(installed, *args)
    assert again.returncode == 0 and "height__seed0: already finished, kept" in again.stderr
    source = installed / "example_plugin" / "height.py"
    source.write_text(source.read_text() + "\n# a changed plugin\n")
    changed = _run(installed, *args)
    assert changed.returncode == 0, changed.stderr[-2000:]
    assert "height__seed0: computed by another version of its plugin" in changed.stderr
    assert "curvature__seed0: already finished, kept" in changed.stderr


@pytest.mark.slow
def test_check_method_passes_the_example_plugins(installed):
    code = ("from methods.checks import check_method; import json; "
            "print(json.dumps([check_method('height'), check_method('point-mlp')]))")
    out = subprocess.run([sys.executable, "-c", code], env=_env(installed), capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    height, point_mlp = json.loads(out.stdout.splitlines()[-1])
    assert height["declared_invariances"] == "passed" and point_mlp["pickle_round_trip"] == "passed"
    assert point_mlp["vertex_permutation_equivariance"].startswith("skipped: point-mlp depends on the vertex order")


def test_a_reference_that_does_not_import_is_one_line(tmp_path, capsys):
    from bench.cli import main

    assert main(["run", "--methods", "no_such_package.saliency:Mine", *TINY, "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no_such_package.saliency:Mine" in err[0] and "ModuleNotFoundError" in err[0]


def test_a_learned_plugin_must_name_its_inputs_and_loss():
    from methods.learning.method import LearnedMethod

    def build(in_channels, cfg):  # never called
        raise AssertionError

    with pytest.raises(TypeError, match="give inputs= one of pointnet2, dgcnn, schellingformer"):
        type("NoInputs", (LearnedMethod,), {}, loss="bce", network=build)


def test_a_built_in_network_cannot_be_swapped_by_an_option():
    from methods.registry import UnknownMethodError, check_method_options, create_method

    with pytest.raises(UnknownMethodError, match="pointnet2 has no option 'network'"):
        check_method_options("pointnet2", {"network": "mypackage.nets:build"})
    with pytest.raises(TypeError, match="'network' is set by a learned plugin's class"):
        create_method("pointnet2", profile="tiny", network="mypackage.nets:build")


def test_plugin_names_that_would_break_a_run_folder_are_left_out(monkeypatch):
    from importlib import metadata

    from methods import plugins

    points = [metadata.EntryPoint(name, "methods.floors:CentroidDistance", plugins.METHOD_GROUP)
              for name in ("ok-name", "bad/name", "all", "curvature")]
    monkeypatch.setattr(metadata, "entry_points", lambda group: points if group == plugins.METHOD_GROUP else [])
    plugins.forget()
    try:
        with pytest.warns(plugins.PluginWarning):
            found = plugins.discovered(taken={"curvature"})
        assert list(found) == ["ok-name"]
        reasons = plugins.broken()
        assert "letters, digits" in reasons["bad/name"]
        assert "taken" in reasons["all"] and "taken" in reasons["curvature"]
    finally:
        plugins.forget()
