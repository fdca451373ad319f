"""The heat guard's fallback against exact geodesics, and mesh-major against per-unit
evaluation (run with `make benchmarks`).

- Fallback: Steiner-point shortest paths (the fallback since the guard stopped retrying
  longer heat times) against the former fallback, truncated exact MMP geodesics (libigl),
  for the same 8 sources at the protocol's truncation radius, on UV capsules whose band
  triangles fail the heat guard (2k and 12.8k faces). Each benchmark also checks the error
  against exact: never below it, and within 1% of sqrt(area) inside the radius.
- Mesh-major: nine saliency maps scored on one mesh with one shared evaluator (what
  `bench run` does now) against one evaluator per map (what every unit paid before).
"""
from __future__ import annotations

import numpy as np
import pytest

from bench.mesh_evaluator import EvalParams, MeshEvaluator
from geometry.geodesic import GeodesicSolver
from shapes.poor_meshes import needle_scan, uv_capsule

SOURCES = 8


@pytest.fixture(scope="module", params=[32, 80], ids=["capsule-2k", "capsule-12.8k"])
def capsule(request):
    mesh = uv_capsule(request.param).mesh
    radius = EvalParams().largest_threshold() * np.sqrt(mesh.area)
    sources = np.random.default_rng(0).choice(mesh.n_vertices, SOURCES, replace=False)
    exact = GeodesicSolver(mesh, backend="exact", exact_radius=radius).from_sources(sources)
    return mesh, radius, sources, exact


def _solve(backend, mesh, radius, sources):
    return GeodesicSolver(mesh, backend=backend, exact_radius=radius).from_sources(sources)


@pytest.mark.benchmark
def test_fallback_steiner(benchmark, capsule):
    mesh, radius, sources, exact = capsule
    benchmark.group = f"geodesic-fallback-{mesh.n_faces}"
    got = benchmark.pedantic(_solve, args=("steiner", mesh, radius, sources), rounds=3, warmup_rounds=1)
    reached = np.isfinite(got)  # Dijkstra stops at the radius: beyond it, inf
    error = (got[reached] - exact[reached]) / np.sqrt(mesh.area)
    assert error.min() >= -1e-9 and error.max() < 0.01
    assert reached[exact < radius - 0.01 * np.sqrt(mesh.area)].all()


@pytest.mark.benchmark
def test_fallback_truncated_exact(benchmark, capsule):
    mesh, radius, sources, exact = capsule
    benchmark.group = f"geodesic-fallback-{mesh.n_faces}"
    got = benchmark.pedantic(_solve, args=("exact", mesh, radius, sources), rounds=1)
    np.testing.assert_allclose(got, exact)


@pytest.fixture(scope="module")
def nine_maps():
    sample = needle_scan(subdivisions=4)  # 8.5k faces, a third of them split into needles
    rng = np.random.default_rng(0)
    smooth = np.sin(4 * sample.mesh.vertices[:, 0])
    maps = [smooth + 0.3 * i * rng.random(sample.mesh.n_vertices) for i in range(9)]
    return sample, maps


def _mesh_major(sample, maps):
    evaluator = MeshEvaluator(sample, EvalParams())
    return [evaluator.grid_f1(m) for m in maps]


def _per_unit(sample, maps):
    return [MeshEvaluator(sample, EvalParams()).grid_f1(m) for m in maps]


@pytest.mark.benchmark
@pytest.mark.parametrize("mode", ["mesh-major", "per-unit"])
def test_evaluation_of_nine_units(benchmark, nine_maps, mode):
    benchmark.group = "evaluation-9-units"
    sample, maps = nine_maps
    fn = _mesh_major if mode == "mesh-major" else _per_unit
    grids = benchmark.pedantic(fn, args=(sample, maps), rounds=3, warmup_rounds=1)
    assert grids == _per_unit(sample, maps)  # the same numbers either way
