"""Speed of the classical baselines MSG and SP on a 10k-vertex mesh (run with `make benchmarks`).

Also times their expensive pieces: MSG's Gaussian-weighted averages (one KD-tree pair query,
eight scales) against the dense V x V formula on a 3k-vertex mesh, and SP's decimation and
3,000 x 3,000 eigen-decomposition. Rounds are kept low: SP costs seconds per call.
"""
from __future__ import annotations

import numpy as np
import pytest

from geometry.decimation import simplify
from geometry.mesh import Mesh
from methods.msg import MeshSaliency, gaussian_weighted_averages
from methods.sp import SpectralSaliency, spectral_saliency
from tests.meshes import bumpy_icosphere_20k

SIGMA_FACTORS = np.array([2, 3, 4, 5, 6, 8, 10, 12]) * 0.003


@pytest.fixture(scope="module")
def mesh10k() -> Mesh:
    return bumpy_icosphere_20k("bumpy-icosphere-10k")  # 10,242 vertices, 20,480 faces


@pytest.fixture(scope="module")
def coarse3k(mesh10k) -> Mesh:
    return simplify(mesh10k, 3000)


def dense_gaussian_averages(points, values, sigmas):
    d2 = ((points[:, None, :] - points[None, :, :]) ** 2).sum(axis=-1)
    out = []
    for sigma in sigmas:
        weights = np.exp(-d2 / (2 * sigma**2)) * (d2 <= (2 * sigma) ** 2)
        out.append(weights @ values / weights.sum(axis=1))
    return np.array(out)


@pytest.mark.benchmark
def test_msg_10k(benchmark, mesh10k):
    benchmark.group = "classical-10k"
    out = benchmark.pedantic(MeshSaliency().predict, args=(mesh10k,), rounds=3, warmup_rounds=1)
    assert out.shape == (mesh10k.n_vertices,)


@pytest.mark.benchmark
def test_sp_10k(benchmark, mesh10k):
    benchmark.group = "classical-10k"
    out = benchmark.pedantic(SpectralSaliency().predict, args=(mesh10k,), rounds=2)
    assert out.shape == (mesh10k.n_vertices,)


@pytest.mark.benchmark
def test_msg_averages_kdtree_3k(benchmark, coarse3k):
    benchmark.group = "msg-averages-3k"
    values = np.random.default_rng(0).standard_normal(coarse3k.n_vertices)
    sigmas = SIGMA_FACTORS * coarse3k.bbox_diagonal
    out = benchmark(gaussian_weighted_averages, coarse3k.vertices, values, sigmas)
    np.testing.assert_allclose(out, dense_gaussian_averages(coarse3k.vertices, values, sigmas), rtol=1e-10)


@pytest.mark.benchmark
def test_msg_averages_dense_3k(benchmark, coarse3k):
    benchmark.group = "msg-averages-3k"
    values = np.random.default_rng(0).standard_normal(coarse3k.n_vertices)
    sigmas = SIGMA_FACTORS * coarse3k.bbox_diagonal
    benchmark.pedantic(dense_gaussian_averages, args=(coarse3k.vertices, values, sigmas), rounds=2)


@pytest.mark.benchmark
def test_sp_decimation_10k_to_3k(benchmark, mesh10k):
    benchmark.group = "sp-parts"
    coarse = benchmark(simplify, mesh10k, 3000)
    assert 2700 <= coarse.n_vertices <= 3300


@pytest.mark.benchmark
@pytest.mark.parametrize("driver", ["evr", "evd"])
def test_sp_spectrum_3k(benchmark, coarse3k, driver):
    """SP's single-scale map at 3k vertices with divide and conquer (the default) and with
    MRRR: read the ratio from one run; the maps agree to 1e-9."""
    benchmark.group = "sp-spectrum-3k"
    out = benchmark.pedantic(spectral_saliency, args=(coarse3k.vertices, coarse3k.faces),
                             kwargs={"eigen_driver": driver}, rounds=2)
    other = spectral_saliency(coarse3k.vertices, coarse3k.faces, eigen_driver="evd" if driver == "evr" else "evr")
    np.testing.assert_allclose(out, other, rtol=0, atol=1e-9 * other.max())


@pytest.mark.benchmark
@pytest.mark.parametrize("precision", ["double", "single"])
def test_sp_precision_3k(benchmark, coarse3k, precision):
    """SP's single-scale map at 3k vertices with float64 eigenvectors (the default) and float32
    ones with float64 Rayleigh quotients: read the ratio from one run; the maps agree within the
    documented 1e-3 of the maximum."""
    benchmark.group = "sp-precision-3k"
    spectral_saliency(coarse3k.vertices, coarse3k.faces, eigen_precision=precision)  # warm-up: the first call is cold
    out = benchmark.pedantic(spectral_saliency, args=(coarse3k.vertices, coarse3k.faces),
                             kwargs={"eigen_precision": precision}, rounds=2)
    other = spectral_saliency(coarse3k.vertices, coarse3k.faces,
                              eigen_precision="double" if precision == "single" else "single")
    np.testing.assert_allclose(out, other, rtol=0, atol=1e-3 * other.max())
