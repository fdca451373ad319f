"""Heat-method fields for 64 sources: the batched solver (`geometry.heat_geodesic`: CHOLMOD
factors, a block of right-hand sides per solve) against potpourri3d's one source at a time,
the solver it replaced for edge-manifold meshes. One group per mesh, so `make benchmarks`
shows their ratio; construction (the intrinsic flips and both factorisations) is timed in
its own group, and the same 64 fields asked for one at a time (as the (t, d) grid's greedy
asks for them) in another. Each benchmark also checks the fields agree within the tolerance of
tests/test_heat_geodesic.py.

Meshes: a bumpy sphere (10,242 vertices, well shaped), `needle-scan` (17,132 vertices, a
third of its faces split into needles) and `real-size` (28,003 vertices, slivers).
"""
from __future__ import annotations

import numpy as np
import pytest

from geometry.heat_geodesic import BatchedHeatSolver
from geometry.mesh import Mesh
from shapes.poor_meshes import bumpy_sphere, poor_mesh

SOURCES = 64


def _bumpy() -> Mesh:
    vertices, faces, _ = bumpy_sphere(5)
    return Mesh(vertices, faces, name="bumpy-10k")


@pytest.fixture(scope="module", params=["bumpy-10k", "needle-scan", "real-size"])
def case(request):
    mesh = _bumpy() if request.param == "bumpy-10k" else poor_mesh(request.param).mesh
    sources = np.random.default_rng(0).choice(mesh.n_vertices, SOURCES, replace=False)
    return request.param, mesh, sources


def _potpourri3d(mesh: Mesh):
    import potpourri3d as pp3d

    return pp3d.MeshHeatMethodDistanceSolver(np.ascontiguousarray(mesh.vertices), np.ascontiguousarray(mesh.faces),
                                             t_coef=1.0, use_robust=True)


@pytest.mark.benchmark
@pytest.mark.parametrize("asked", ["in-one-call", "one-at-a-time"])
@pytest.mark.parametrize("solver", ["potpourri3d", "batched"])
def test_fields_of_64_sources(benchmark, case, solver, asked):
    name, mesh, sources = case
    benchmark.group = f"heat-64-sources-{asked}-{name}"
    if solver == "potpourri3d":  # one source per solve either way
        one = _potpourri3d(mesh)

        def solve():
            return np.stack([one.compute_distance(int(s)) for s in sources])
    else:
        batched = BatchedHeatSolver(mesh.vertices, mesh.faces)

        def solve():
            if asked == "in-one-call":
                return batched.distances(sources)
            return np.concatenate([batched.distances(sources[i:i + 1]) for i in range(len(sources))])
    fields = benchmark.pedantic(solve, rounds=3, warmup_rounds=1)
    reference = np.stack([_potpourri3d(mesh).compute_distance(int(s)) for s in sources[:4]])
    assert np.abs(fields[:4] - reference).max() < 4e-3 * np.sqrt(mesh.area)


@pytest.mark.benchmark
@pytest.mark.parametrize("solver", ["potpourri3d", "batched"])
def test_construction(benchmark, case, solver):
    name, mesh, _ = case
    benchmark.group = f"heat-construction-{name}"
    build = (lambda: _potpourri3d(mesh)) if solver == "potpourri3d" else (
        lambda: BatchedHeatSolver(mesh.vertices, mesh.faces))
    benchmark.pedantic(build, rounds=3, warmup_rounds=1)
