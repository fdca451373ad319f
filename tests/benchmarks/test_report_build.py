"""`bench report` of a small run folder of real-size meshes (run with `make benchmarks`).

The folder: `bench run` of random, centroid and curvature on 40 bumpy, stretched spheres of
20,480 faces (about the real collection's median of 16k; GT: the vertex nearest each bump),
which the split makes 6 test meshes. Three builds of its report, in one group, so that
`make benchmarks` shows their ratio:

- "before": the report as it was built before its meshes were shared and bounded, rebuilt here
  as the reference: every mesh of the dataset read again for the saliency figure and again for
  the page, the figure drawing whole meshes, each page mesh simplified anew (no cache);
- "first": the report now, its display cache emptied before each build (a first report);
- "cached": the report now, a later build reusing the cached display meshes.
"""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

N_MESHES = 40


def write_meshes(folder: Path) -> None:
    """N_MESHES bumpy spheres (icosphere level 5, 20,480 faces), stretched 1:1 to 3:1, as PLY with GT."""
    import trimesh

    from shapes.poor_meshes import bumpy_sphere

    folder.mkdir(parents=True)
    for k in range(N_MESHES):
        vertices, faces, axes = bumpy_sphere(5, seed=k)
        gt = np.unique(np.argmax((vertices / np.linalg.norm(vertices, axis=1, keepdims=True)) @ axes.T, axis=0))
        vertices = vertices * np.array([1.0 + (k % 5) / 2, 1.0, 1.0])
        trimesh.Trimesh(vertices, faces, process=False).export(folder / f"bumpy-{k:02d}.ply")
        (folder / f"bumpy-{k:02d}.pid").write_text("".join(f"{i}\n" for i in gt))


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> tuple[Path, Path]:
    from bench.cli import main as bench_main

    work = tmp_path_factory.mktemp("report-build")
    write_meshes(work / "meshes")
    out, cache = work / "run", work / "cache"
    assert bench_main(["run", "--methods", "random,centroid,curvature", "--dataset", "folder", "--data-root",
                       str(work / "meshes"), "--out", str(out), "--cache-dir", str(cache)]) == 0
    return out, cache


def build_before(run_dir: Path, cache: Path, monkeypatch) -> None:
    """The reference: `write_report` with whole meshes in the figures, no display cache, and a
    `RunMeshes` that reads every mesh of the dataset on each request, as each figure and the
    page did on their own."""
    import reports.report as report
    from bench.cache import GeometryCache
    from reports.display import RunMeshes
    from shapes.catalog import load_samples

    class EachRequest(RunMeshes):
        def samples(self, mesh_ids):
            cfg = self.data.config
            every = load_samples(cfg["dataset"], data_root=cfg.get("data_root"), cache=GeometryCache(cache))
            wanted = {str(m) for m in mesh_ids}
            return {s.mesh_id: s for s in every if s.mesh_id in wanted}

    with monkeypatch.context() as patch:
        patch.setattr(report, "RunMeshes", lambda data, **kw: EachRequest(data, **{**kw, "display_cache": False}))
        report.write_report(run_dir, cache_dir=cache, figure_faces=None, display_cache=False, log=lambda m: None)


def build_now(run_dir: Path, cache: Path, *, keep_cache: bool) -> None:
    from bench.store import RunStore
    from reports.report import write_report

    if not keep_cache:
        shutil.rmtree(RunStore(run_dir).display_dir, ignore_errors=True)
    write_report(run_dir, cache_dir=cache, log=lambda m: None)


@pytest.mark.benchmark
@pytest.mark.parametrize("implementation", ["before", "first", "cached"])
def test_report_build(benchmark, run_dir, implementation, monkeypatch):
    folder, cache = run_dir
    benchmark.group = "report-build-6-test-meshes-20k"
    if implementation == "before":
        def build():
            build_before(folder, cache, monkeypatch)
    else:
        def build():
            build_now(folder, cache, keep_cache=implementation == "cached")
    build()  # imports, plotly.js written once, and the cache filled for "cached"
    benchmark.pedantic(build, rounds=3)
    page = folder / "report" / "index.html"
    assert page.stat().st_size > 100_000 and (folder / "report" / "saliency_grid.png").stat().st_size > 10_000
