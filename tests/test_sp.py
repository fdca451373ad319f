"""SP (Song, Liu, Martin, Rosin 2014) and the decimation / transfer it runs through.

Tolerances: the spectral saliency matches a plain dense reference to 1e-8 relative to its
maximum. The contracts every method shares (config, rebuild, pickle, permutation, the declared
invariances) are generated for SP's defaults by tests/test_method_contracts.py; here they are
run on the decimating variants, with the tolerances tests/method_checks.py states (measured:
invariances about 1e-13, decimation included, since decimation runs in the principal frame;
permutation about 2e-5 of the range, float32 eigenvectors).
"""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from geometry.decimation import barycentric_transfer, decimate, nearest_vertex_map, principal_box_diagonal, simplify
from methods.sp import (
    SpectralSaliency,
    adaptive_factor,
    degenerate_group_mean,
    edge_weights,
    gaussian_filter_positions,
    laplacian_eigenpairs,
    log_spectrum,
    moving_average,
    operator_saliency,
    quantise_to_max,
    scale_normalised,
    spectral_operator,
    spectral_saliency,
)
from tests import method_checks as checks
from tests.meshes import noisy_ellipsoid, rigidly_moved, spiky_sphere


def normalised(values: np.ndarray) -> np.ndarray:
    return (values - values.min()) / (values.max() - values.min())


def reference_spectral_saliency(vertices: np.ndarray, faces: np.ndarray, taps: int = 9) -> np.ndarray:
    """Song et al. 2014, section 3, written plainly: dense W, dense eigh, explicit loops.

    Positions are divided by the principal bounding-box diagonal first, as the method does.
    """
    v = vertices / principal_box_diagonal(vertices)
    n = len(v)
    w = np.zeros((n, n))
    for a, b, c in faces:
        for i, j in ((a, b), (b, c), (c, a)):
            w[i, j] = w[j, i] = 1.0 / np.sum((v[i] - v[j]) ** 2)
    laplacian = np.diag(w.sum(axis=1)) - w
    eigenvalues, basis = np.linalg.eigh(laplacian)
    magnitude = np.abs(eigenvalues)
    magnitude[0] = 1.0
    magnitude[magnitude <= 1e-9 * magnitude.max()] = 1.0  # further components' zero eigenvalues
    log_values = np.log(magnitude)
    average = np.zeros(n)
    for f in range(n):
        window = [log_values[g] for g in range(f - taps // 2, f + taps // 2 + 1) if 0 <= g < n]
        average[f] = sum(window) / len(window)
    gain = np.exp(np.abs(log_values - average))
    # equal eigenvalues (here: one zero per component) share the mean gain, so that the
    # result does not depend on the basis eigh picks inside their eigenspace
    for f in range(n):
        equal = np.abs(eigenvalues - eigenvalues[f]) <= 1e-8 * magnitude.max()
        gain[f] = np.mean(np.exp(np.abs(log_values - average))[equal])
    s = basis @ np.diag(gain) @ basis.T * w
    return np.abs(s).sum(axis=1)


# -- pieces -----------------------------------------------------------------------------------

@pytest.mark.parametrize("n", [1, 4, 9, 30])
def test_moving_average_matches_loop(n):
    values = np.random.default_rng(n).standard_normal(n)
    expected = [np.mean(values[max(0, f - 4): f + 5]) for f in range(n)]
    np.testing.assert_allclose(moving_average(values, 9), expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(moving_average(np.full(n, 2.5), 9), 2.5)  # constant: R = 0, ends included


def test_log_spectrum_sets_zero_eigenvalues_to_one():
    got = log_spectrum(np.array([-1e-14, 3e-15, 2.0, 5.0]))
    np.testing.assert_allclose(got, [0.0, 0.0, np.log(2.0), np.log(5.0)])
    assert log_spectrum(np.array([0.3, 2.0]))[0] == 0.0  # lambda_0 := 1 whatever its value


def test_degenerate_group_mean():
    eigenvalues = np.array([0.0, 1.0, 1.0 + 1e-12, 1.0, 2.0, 3.0, 3.0])
    values = np.array([1.0, 2.0, 4.0, 6.0, 5.0, 1.0, 3.0])
    np.testing.assert_allclose(degenerate_group_mean(values, eigenvalues, 1e-8), [1, 4, 4, 4, 5, 2, 2])


@pytest.mark.parametrize("two_components", [False, True])
def test_spectral_saliency_matches_dense_reference(two_components):
    mesh = noisy_ellipsoid(2)
    vertices, faces = mesh.vertices, mesh.faces
    if two_components:  # two zero eigenvalues
        vertices = np.concatenate([vertices, 0.5 * vertices[::-1] + 3.0])
        faces = np.concatenate([faces, 2 * len(mesh.vertices) - 1 - faces])
    got = spectral_saliency(vertices, faces)
    expected = reference_spectral_saliency(vertices, faces)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-8 * expected.max())


@pytest.mark.slow
def test_eigen_drivers_give_the_same_saliency():
    """Divide and conquer (the default) against MRRR on a 2.6k-vertex mesh; documented
    tolerance 1e-9 of the maximum (measured at most 3e-12 at n = 3,001)."""
    mesh = noisy_ellipsoid(4)
    coarse = SpectralSaliency().coarse_mesh(mesh)
    evr = spectral_saliency(coarse.vertices, coarse.faces, eigen_driver="evr")
    evd = spectral_saliency(coarse.vertices, coarse.faces, eigen_driver="evd")
    np.testing.assert_allclose(evr, evd, rtol=0, atol=1e-9 * evd.max())
    with pytest.raises(ValueError, match="eigen_driver"):
        SpectralSaliency(eigen_driver="qr")


@pytest.mark.slow
def test_single_precision_eigenvectors_with_rayleigh_quotients():
    """eigen_precision="single": float32 eigenvectors, float64 Rayleigh-quotient eigenvalues.
    The eigenvalues agree with float64's to 3e-8 of the largest and the 50 lowest to 1e-4 of
    lambda_1 (measured 9.5e-9 and 1.2e-5; float32's own eigenvalues: 7.5e-6 and 3.4e-3);
    the map agrees to the documented 1e-3 of its maximum (measured at most 3.2e-4 on 8
    synthetic v2 meshes at n = 3,000)."""
    mesh = noisy_ellipsoid(4)
    coarse = SpectralSaliency().coarse_mesh(mesh)
    vertices = scale_normalised(coarse.vertices)
    edges = coarse.edges
    weights = edge_weights(vertices, edges)
    n = len(vertices)
    exact_values, _ = laplacian_eigenpairs(n, edges, weights)
    values, basis = laplacian_eigenpairs(n, edges, weights, precision="single")
    assert basis.dtype == np.float64 and np.all(np.diff(values) >= 0)
    # A near-degenerate pair (18559.09 and 18559.18 here) may rotate inside its plane between
    # float paths: its Rayleigh quotients then move, their sum does not. So clusters closer than
    # 100x the tolerance are compared by their sums (measured on numpy's baseline path).
    atol = 3e-8 * exact_values.max()
    starts = np.r_[0, np.flatnonzero(np.diff(exact_values) > 100 * atol) + 1]
    sizes = np.diff(np.r_[starts, n])
    gaps = np.abs(np.add.reduceat(values, starts) - np.add.reduceat(exact_values, starts))
    assert np.all(gaps <= atol * sizes), (gaps / sizes).max() / atol
    np.testing.assert_allclose(values[1:50], exact_values[1:50], rtol=0, atol=1e-4 * exact_values[1])
    double = spectral_saliency(coarse.vertices, coarse.faces)
    single = spectral_saliency(coarse.vertices, coarse.faces, eigen_precision="single")
    assert not np.array_equal(single, double)
    np.testing.assert_allclose(single, double, rtol=0, atol=1e-3 * double.max())
    with pytest.raises(ValueError, match="eigen_precision"):
        SpectralSaliency(eigen_precision="half")


def test_quantise_to_max_uses_one_grid_below_the_largest_power_of_two():
    # max 1.0 lies in [2^0, 2^1): q = 2^(1 - 4); 0.3 / 0.125 = 2.4 -> 2
    np.testing.assert_array_equal(quantise_to_max(np.array([0.3, 1.0, 0.0, 0.06]), 4), [0.25, 1.0, 0.0, 0.0])
    # max 0.75 lies in [2^-1, 2^0): q = 2^-4; 0.3 / 0.0625 = 4.8 -> 5
    np.testing.assert_array_equal(quantise_to_max(np.array([0.3, 0.75]), 4), [0.3125, 0.75])
    np.testing.assert_array_equal(quantise_to_max(np.zeros(3), 4), np.zeros(3))


class CountingMemo:
    """A dict standing in for the geometry cache, counting computations."""

    def __init__(self) -> None:
        self.entries: dict[str, dict] = {}
        self.computed = 0

    def get_or_compute(self, key, compute):
        import json

        text = json.dumps(key, sort_keys=True)
        if text not in self.entries:
            self.computed += 1
            self.entries[text] = compute()
        return self.entries[text]


def test_memo_keeps_the_coarse_map_under_its_operator():
    """The second prediction and the nearest-vertex transfer reuse the coarse map, a mesh with
    other positions or another spectral option computes its own, and every map equals the one
    computed without the memo."""
    mesh, method, memo = noisy_ellipsoid(4), SpectralSaliency(target_vertices=600), CountingMemo()
    plain = method.predict(mesh)
    np.testing.assert_array_equal(method.predict(mesh, memo=memo), plain)
    np.testing.assert_array_equal(method.predict(mesh, memo=memo), plain)
    nearest = SpectralSaliency(target_vertices=600, transfer="nearest")
    np.testing.assert_array_equal(nearest.predict(mesh, memo=memo), nearest.predict(mesh))
    assert memo.computed == 1
    other = noisy_ellipsoid(4, seed=2)
    np.testing.assert_array_equal(method.predict(other, memo=memo), method.predict(other))
    seven = SpectralSaliency(target_vertices=600, taps=7)
    np.testing.assert_array_equal(seven.predict(mesh, memo=memo), seven.predict(mesh))
    assert memo.computed == 3 and not np.array_equal(seven.predict(mesh), plain)


def test_saliency_bits_round_the_coarse_map_onto_its_grid():
    mesh = noisy_ellipsoid(2)
    n, edges, weights = spectral_operator(mesh.vertices, mesh.faces)
    exact = operator_saliency(n, edges, weights)
    rounded = operator_saliency(n, edges, weights, saliency_bits=20)
    step = 2.0 ** (int(np.frexp(exact.max())[1]) - 20)
    np.testing.assert_array_equal(rounded / step, np.rint(rounded / step))
    assert np.abs(rounded - exact).max() <= step / 2 and not np.array_equal(rounded, exact)


def test_adaptive_factor_matches_loop():
    mesh = noisy_ellipsoid(1)
    edges = mesh.edges
    lengths = {tuple(e): np.linalg.norm(mesh.vertices[e[0]] - mesh.vertices[e[1]]) for e in edges}
    c = np.mean(list(lengths.values()))
    expected = [c / np.mean([length for e, length in lengths.items() if v in e]) + 1.0 for v in range(mesh.n_vertices)]
    np.testing.assert_allclose(adaptive_factor(mesh.vertices, edges), expected, rtol=1e-12)


def test_gaussian_filter_positions_matches_loop():
    rng = np.random.default_rng(0)
    samples, queries = rng.random((200, 3)), rng.random((20, 3))
    variances = rng.uniform(0.005, 0.02, 20)
    got = gaussian_filter_positions(queries, samples, variances, cutoff=2.5)
    for q, t, out in zip(queries, variances, got, strict=True):
        d2 = np.sum((samples - q) ** 2, axis=1)
        near = d2 <= 2.5**2 * t
        weight = np.exp(-d2[near] / (2 * t))
        expected = (weight[:, None] * samples[near]).sum(axis=0) / weight.sum() if near.any() else q
        np.testing.assert_allclose(out, expected, rtol=1e-12)


# -- decimation and transfer ----------------------------------------------------------------

def test_decimate_reaches_target_and_maps_every_vertex():
    mesh = noisy_ellipsoid(4)  # 2562 vertices
    coarse, vertex_map = decimate(mesh, 800)
    assert 700 <= coarse.n_vertices <= 880
    assert vertex_map.shape == (mesh.n_vertices,) and vertex_map.dtype == np.int64
    assert vertex_map.min() >= 0 and vertex_map.max() < coarse.n_vertices
    distance = np.linalg.norm(mesh.vertices - coarse.vertices[vertex_map], axis=1)
    np.testing.assert_array_equal(vertex_map, nearest_vertex_map(mesh.vertices, coarse))
    assert distance.max() < 0.1 * principal_box_diagonal(mesh.vertices)
    same, identity = decimate(mesh, 5000)
    assert same is mesh and np.array_equal(identity, np.arange(mesh.n_vertices))


def test_barycentric_transfer_is_exact_at_vertices_and_for_linear_fields():
    mesh = noisy_ellipsoid(4)
    coarse = simplify(mesh, 600)
    at_vertices = barycentric_transfer(coarse.vertices, coarse)
    field = coarse.vertices @ np.array([0.3, -1.0, 2.0])
    np.testing.assert_allclose(at_vertices @ field, field, atol=1e-9)
    transfer = barycentric_transfer(mesh.vertices, coarse)
    assert transfer.shape == (mesh.n_vertices, coarse.n_vertices)
    np.testing.assert_allclose(np.asarray(transfer.sum(axis=1)).ravel(), 1.0)
    # a linear field is reproduced exactly at each query's closest point on the coarse surface
    import igl

    _, _, closest = igl.point_mesh_squared_distance(mesh.vertices, coarse.vertices, coarse.faces)
    np.testing.assert_allclose(transfer @ field, closest @ np.array([0.3, -1.0, 2.0]), atol=1e-9)


@pytest.mark.parametrize("backend", ["qslim", "fast_simplification"])
def test_decimation_moves_with_the_mesh(backend):
    mesh = noisy_ellipsoid(4)
    moved = rigidly_moved(mesh)
    a, b = simplify(mesh, 700, backend=backend), simplify(moved, 700, backend=backend)
    assert 600 <= a.n_vertices <= 770
    np.testing.assert_array_equal(a.faces, b.faces)
    np.testing.assert_allclose(rigidly_moved(a).vertices, b.vertices, atol=1e-9)


def test_qslim_falls_back_on_non_manifold_input():
    mesh = noisy_ellipsoid(4)
    a, b = mesh.faces[0, 0], mesh.faces[0, 1]  # a third face on the edge (a, b)
    vertices = np.concatenate([mesh.vertices, [[0.0, 0.0, 2.0]]])
    faces = np.concatenate([mesh.faces, [[a, b, len(mesh.vertices)]]])
    from geometry.decimation import is_edge_manifold
    from geometry.mesh import Mesh

    assert not is_edge_manifold(faces)
    coarse = simplify(Mesh(vertices, faces), 800)
    assert 700 <= coarse.n_vertices <= 880


# -- the method -------------------------------------------------------------------------------

@pytest.mark.parametrize("options", [{"target_vertices": None}, {"target_vertices": 300},
                                     {"target_vertices": 300, "transfer": "nearest"}])
def test_decimated_variants_keep_the_invariances_and_the_vertex_order_equivariance(options):
    mesh = noisy_ellipsoid(3)
    method = SpectralSaliency(**options)
    assert method.invariances == ("rigid", "translation", "scale") and not method.vertex_order_dependence
    checks.check_declared_invariances(method, mesh)
    checks.check_vertex_permutation_equivariance(method, mesh)


def test_fast_simplification_declares_its_vertex_order_dependence():
    method = SpectralSaliency(target_vertices=300, simplifier="fast_simplification")
    checks.check_declared_order_dependence(method, noisy_ellipsoid(3))


def test_symmetric_mesh_does_not_depend_on_the_eigenbasis():
    sphere = trimesh.creation.icosphere(2)  # eigenvalues of multiplicity 3, 5, ...
    from scipy.spatial.transform import Rotation

    rotation = Rotation.from_euler("xyz", [0.3, -1.1, 2.0]).as_matrix()
    a = spectral_saliency(sphere.vertices, sphere.faces, normalise_scale=False)
    b = spectral_saliency(sphere.vertices @ rotation.T, sphere.faces, normalise_scale=False)
    np.testing.assert_allclose(a, b, rtol=1e-6)


def test_small_mesh_is_not_decimated():
    mesh = noisy_ellipsoid(2)  # fewer vertices than the 3,000 target: the full mesh is used as it is
    assert mesh.n_vertices < 3000
    expected = reference_spectral_saliency(mesh.vertices, mesh.faces)  # the dense reference, not the wrapper's core
    exact = SpectralSaliency(saliency_bits=None).predict(mesh)
    np.testing.assert_allclose(exact, expected, rtol=0, atol=1e-8 * expected.max())
    # the default rounds onto a grid: within half its step (at most 2^-20 of the maximum)
    np.testing.assert_allclose(SpectralSaliency().predict(mesh), expected, rtol=0, atol=2.0**-20 * expected.max())
    # single-precision eigenvectors: within the documented 1e-3 of the maximum
    np.testing.assert_allclose(SpectralSaliency(eigen_precision="single").predict(mesh), expected, rtol=0,
                               atol=1e-3 * expected.max())


def test_top_saliency_at_protrusions():
    mesh, centres, angle = spiky_sphere()
    saliency = SpectralSaliency(target_vertices=1000).predict(mesh)
    top = np.argsort(-saliency)[: mesh.n_vertices // 100]  # top 1 %
    assert angle[top].max() < 0.35  # on a cusp (width 0.25 rad) or its first ring outside
    unit = mesh.vertices / np.linalg.norm(mesh.vertices, axis=1, keepdims=True)
    assert set(np.argmax(unit[top] @ centres.T, axis=1).tolist()) == set(range(5))  # every cusp is found


def test_decimated_saliency_is_well_formed_and_non_negative():
    mesh, _, _ = spiky_sphere(3)
    method = SpectralSaliency(target_vertices=300)
    checks.check_well_formed(method, mesh)
    assert method.predict(mesh).min() >= 0


def test_multiscale_variant_runs():
    mesh = noisy_ellipsoid(3)
    # eps = 0.002 * diagonal barely moves the vertices of so coarse a mesh: a larger eps
    # exercises the filter
    method = SpectralSaliency(target_vertices=200, scales=(1, 2), eps_fraction=0.03)
    out = method.predict(mesh)
    assert out.shape == (mesh.n_vertices,) and np.all(np.isfinite(out)) and out.min() >= 0 and out.max() > 0
    assert not np.allclose(normalised(out), normalised(SpectralSaliency(target_vertices=200).predict(mesh)))


def test_options_are_normalised_and_recorded_as_json_writes_them():
    method = SpectralSaliency(target_vertices=500.0, scales=[1, 2], taps=7.0)
    assert method.target_vertices == 500 and method.scales == (1.0, 2.0) and method.taps == 7
    assert method.config()["scales"] == [1.0, 2.0] and SpectralSaliency().config()["scales"] is None
    with pytest.raises(ValueError, match="^sp: transfer must be one of"):
        SpectralSaliency(transfer="linear")


def test_units_recorded_before_the_float64_default_are_rebuilt_as_they_were_made():
    """A unit recorded with float32 eigenvectors and without the grid is rebuilt with both by
    `bench robustness`; a unit recorded now with nothing but its defaults gets the defaults."""
    from bench.robustness import recorded_options

    made = SpectralSaliency(eigen_precision="single").config()
    made.pop("saliency_bits")
    before = recorded_options({"method": "sp", "options": {"seed": 0}, "method_config": made})
    assert before == {"saliency_bits": None, "eigen_precision": "single", "seed": 0}
    now = recorded_options({"method": "sp", "options": {"seed": 0}, "method_config": SpectralSaliency().config()})
    assert now == {"seed": 0}
