"""SP: Song, Liu, Martin, Rosin, "Mesh Saliency via Spectral Processing", ACM TOG 33(1), 2014.

Single-scale saliency, on a mesh simplified to about 3,000 vertices:

    W_ij = 1 / |v_i - v_j|^2 for each edge (i, j), 0 otherwise;  L = D - W, D = diag(W 1)
    L = B Lambda B^T                                   (full eigen-decomposition, ascending)
    Lg(f) = log |lambda_f|, with lambda_0 := 1                     (log-Laplacian spectrum)
    A(f) = (1 / 9) sum_{g = f-4..f+4} Lg(g)                         (9-tap moving average)
    R(f) = |Lg(f) - A(f)|                                             (spectral irregularity)
    S = B diag(exp(R)) B^T (.) W,   s(i) = sum_j |S_ij|                        (saliency)

and s is carried back to every vertex of the full mesh.

Multi-scale saliency (the paper's multi-scale extension as we read it; `scales=(1, 2, 3, 4, 5)`): the
mesh geometry is Gaussian-filtered at t = scale * eps^2, eps = 0.002 * diagonal, giving M_t,
and at k(v) * t with the per-vertex factor of eq. 17, k(v) = c / (mean length of v's edges) + 1
(c: mean edge length of the mesh), giving M_kt; the saliency of a scale is |s(M_kt) - s(M_t)|
and the map is the sum over scales.

What the paper leaves open, and what this module does [suite choices, all parameters]:
- scale: positions are divided by the bounding-box diagonal before W is built, so that W, the
  spectrum and lambda_0 := 1 do not depend on the mesh's units (without it, log|lambda| shifts
  by -2 log s under a scaling by s except at f = 0, and the map would change); the box is
  aligned with the principal axes (`diagonal="principal"`), so that a rotation changes
  nothing either; `diagonal="axis_aligned"` is the literal box (eps uses the same box);
- zero eigenvalues: a mesh with c components has c zero eigenvalues; every eigenvalue with
  |lambda| <= zero_tolerance * max |lambda| is set to 1 (the paper's lambda_0 := 1, for each
  component);
- moving-average boundary: the window is cut at the ends of the spectrum and the mean taken
  over the taps that exist (so a constant spectrum has R = 0 everywhere, ends included);
- (.) is the element-wise (Hadamard) product with W, so only edge entries of
  B diag(exp(R)) B^T count; they are computed edge by edge (O(E n)), never as the dense n x n
  product (O(n^3)), which gives the same numbers;
- repeated eigenvalues (symmetric shapes): B is then only defined up to a rotation inside each
  eigenspace and the paper's S depends on that arbitrary choice; with
  `average_degenerate=True` exp(R) is averaged over each group of equal eigenvalues (relative
  gap <= degenerate_tolerance), which makes S a function of L alone; on real meshes no group
  has more than one member and nothing changes;
- simplification: `geometry.decimation.simplify` to `target_vertices` with libigl's QSlim, the
  paper's simplifier (`simplifier="qslim"`; fast-simplification where QSlim cannot run, e.g.
  non-manifold meshes), in the mesh's principal frame; skipped when the mesh is no larger;
  the map back is barycentric on the closest point of the simplified surface
  (`transfer="barycentric"`) or the nearest simplified vertex (`transfer="nearest"`);
- multi-scale filter: Gaussian weights exp(-|x - v|^2 / (2 t)) over the vertices x of the
  full mesh within radius 2.5 sqrt(t) of the simplified vertex v (v moves to the weighted
  mean; v itself is not a sample unless it is a vertex of the full mesh). Filtering with the
  full mesh's vertices matters: at these t the radius (0.005 - 0.011 * diagonal) is below the
  simplified mesh's edge length, so filtering the simplified mesh with its own vertices would
  change nothing. k and c come from the simplified mesh. No final smoothing of the sum.
  Even so the filter moves vertices little (2 to 8 full-mesh vertices per ball on the 10k
  rocker-arm): the variant follows the paper as read, and `eps_fraction` is exposed.

The same map on every CPU [suite choices]:
- `eigen_precision="double"` is the default: LAPACK's float64 divide and conquer. float32
  eigenvectors (`"single"`, with float64 Rayleigh-quotient eigenvalues, `laplacian_eigenpairs`;
  stated tolerance 1e-3 of the maximum of the float64 map) take less time but round with the
  BLAS kernels the CPU selects: between two kernel sets of one machine the map moved by up to
  7.4e-3 of its maximum and the extracted points of 18 of 60 test meshes changed; in float64
  the map moves by at most 1.2e-10 (docs/sp.md);
- `saliency_bits=20`: the coarse map, and again the map carried to the full mesh, are rounded
  to the nearest multiple of 2^(e - 20), 2^(e - 1) <= max < 2^e (`quantise_to_max`: 2^-20 to
  2^-19 of the maximum, exact operations), so that those last bits cannot reach the map or
  reorder the extraction, unless a value lies within them of a rounding boundary (none of the
  60 x 3,000 coarse values measured did). None: the unrounded map.

What SP's map follows on real meshes, its cost, the choice of eigen-solver and the precision
measurements are in docs/sp.md, with their commands.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import scipy.linalg
import scipy.sparse
from scipy.spatial import cKDTree

from geometry.decimation import (
    BACKENDS,
    DIAGONALS,
    barycentric_transfer,
    box_diagonal,
    nearest_vertex_map,
    simplify,
)
from geometry.measure import unique_edges
from geometry.mesh import Mesh
from methods.base import ClassicalMethod, floats, option, optional
from methods.memo import Memo, array_digest, source_digest

TRANSFERS = ("barycentric", "nearest")
EIGEN_DRIVERS = ("evd", "evr")
EIGEN_PRECISIONS = ("double", "single")
# [suite choice] the coarse map's grid: 2^-20 to 2^-19 of its maximum (module docstring, docs/sp.md)
SALIENCY_BITS = 20




def scale_normalised(vertices: np.ndarray, diagonal: str = "principal") -> np.ndarray:
    """(V, 3) positions minus their centroid, divided by the bounding-box diagonal.

    Args:
        vertices: (V, 3).
        diagonal: "principal" (`principal_box_diagonal`) or "axis_aligned".
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    return (vertices - vertices.mean(axis=0)) / (box_diagonal(vertices, diagonal) or 1.0)


def edge_weights(vertices: np.ndarray, edges: np.ndarray, *, floor: float = 1e-12) -> np.ndarray:
    """(E,) W_ij = 1 / max(|v_i - v_j|^2, floor): the paper's weights, floored against
    coincident vertices (floor in the units of `vertices`, i.e. of the diagonal after
    `scale_normalised`)."""
    d2 = np.sum((vertices[edges[:, 0]] - vertices[edges[:, 1]]) ** 2, axis=1)
    return 1.0 / np.maximum(d2, floor)


def laplacian_coo(n: int, edges: np.ndarray, weights: np.ndarray) -> scipy.sparse.coo_matrix:
    """(n, n) sparse L = D - W from (E, 2) edges and their (E,) weights."""
    rows = np.concatenate([edges[:, 0], edges[:, 1], np.arange(n)])
    cols = np.concatenate([edges[:, 1], edges[:, 0], np.arange(n)])
    degree = np.bincount(edges[:, 0], weights, minlength=n) + np.bincount(edges[:, 1], weights, minlength=n)
    return scipy.sparse.coo_matrix((np.concatenate([-weights, -weights, degree]), (rows, cols)), shape=(n, n))


def dense_laplacian(n: int, edges: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """(n, n) L = D - W from (E, 2) edges and their (E,) weights."""
    laplacian = np.zeros((n, n), dtype=np.float64)
    laplacian[edges[:, 0], edges[:, 1]] = -weights
    laplacian[edges[:, 1], edges[:, 0]] = -weights
    laplacian[np.arange(n), np.arange(n)] = -laplacian.sum(axis=1)
    return laplacian


def laplacian_eigenpairs(n: int, edges: np.ndarray, weights: np.ndarray, *, driver: str = "evd",
                         precision: str = "double") -> tuple[np.ndarray, np.ndarray]:
    """Ascending eigenvalues (n,) and orthonormal eigenvectors (n, n) of L = D - W, float64.

    precision="double": LAPACK's float64 solver. precision="single": the float32 solver for the
    eigenvectors (2.5x less time at n = 3,000), each eigenvalue then recomputed in float64 as
    the Rayleigh quotient of its vector, lambda_f = b_f^T L b_f / |b_f|^2, whose error is
    quadratic in the vector's (float32's own eigenvalues are only accurate to about
    1e-7 max|lambda|, coarser than `degenerate_tolerance`, and the low ones enter log|lambda|).
    """
    if driver not in EIGEN_DRIVERS:
        raise ValueError(f"eigen_driver must be one of {EIGEN_DRIVERS}, got {driver!r}")
    if precision not in EIGEN_PRECISIONS:
        raise ValueError(f"eigen_precision must be one of {EIGEN_PRECISIONS}, got {precision!r}")
    if precision == "double":
        return scipy.linalg.eigh(dense_laplacian(n, edges, weights), check_finite=False, driver=driver)
    sparse = scipy.sparse.csr_matrix(laplacian_coo(n, edges, weights))
    _, basis32 = scipy.linalg.eigh(sparse.astype(np.float32).toarray(), check_finite=False, driver=driver,
                                   overwrite_a=True)
    basis = basis32.astype(np.float64)
    del basis32
    quotients = np.einsum("if,if->f", basis, sparse @ basis) / np.einsum("if,if->f", basis, basis)
    if np.all(np.diff(quotients) >= 0):
        return quotients, basis
    order = np.argsort(quotients, kind="stable")
    return quotients[order], basis[:, order]


def log_spectrum(eigenvalues: np.ndarray, *, zero_tolerance: float = 1e-9) -> np.ndarray:
    """(n,) Lg(f) = log|lambda_f| with lambda_0 and every other zero eigenvalue set to 1.

    Args:
        eigenvalues: (n,) ascending eigenvalues of L.
        zero_tolerance: |lambda| <= zero_tolerance * max|lambda| counts as zero.
    """
    magnitude = np.abs(np.asarray(eigenvalues, dtype=np.float64))
    is_zero = magnitude <= zero_tolerance * magnitude.max()
    is_zero[0] = True
    return np.log(np.where(is_zero, 1.0, magnitude))


def moving_average(values: np.ndarray, taps: int = 9) -> np.ndarray:
    """(n,) centred moving average over `taps` (odd) entries, the window cut at both ends."""
    if taps < 1 or taps % 2 == 0:
        raise ValueError(f"taps must be a positive odd number, got {taps}")
    half = taps // 2
    padded = np.concatenate([[0.0], np.cumsum(values, dtype=np.float64)])
    index = np.arange(len(values))
    low = np.maximum(index - half, 0)
    high = np.minimum(index + half + 1, len(values))
    return (padded[high] - padded[low]) / (high - low)


def spectral_irregularity(log_values: np.ndarray, taps: int = 9) -> np.ndarray:
    """(n,) R(f) = |Lg(f) - A(f)| (spectral irregularity)."""
    return np.abs(log_values - moving_average(log_values, taps))


def degenerate_group_mean(values: np.ndarray, eigenvalues: np.ndarray, tolerance: float) -> np.ndarray:
    """(n,) values averaged over runs of equal ascending eigenvalues (relative gap <= tolerance)."""
    scale = float(np.max(np.abs(eigenvalues))) or 1.0
    starts = np.concatenate([[True], np.diff(eigenvalues) > tolerance * scale])
    group = np.cumsum(starts) - 1
    sums = np.bincount(group, values)
    counts = np.bincount(group)
    return (sums / counts)[group]


def quantise_to_max(values: np.ndarray, bits: int) -> np.ndarray:
    """(N,) values rounded to the nearest multiple of q = 2^(e - bits), 2^(e-1) <= max|values| < 2^e.

    One grid for every value, `bits` binary digits for the largest (q is 2^-bits to 2^(1-bits)
    of the maximum); exact operations only (division and product by a power of two, rint).
    All-zero or non-finite input is returned as it is.
    """
    values = np.asarray(values, dtype=np.float64)
    top = float(np.max(np.abs(values))) if len(values) else 0.0
    if top == 0.0 or not np.isfinite(top):
        return values.copy()
    step = np.ldexp(1.0, int(np.frexp(top)[1]) - bits)
    return np.rint(values / step) * step


def spectral_operator(vertices: np.ndarray, faces: np.ndarray, *, normalise_scale: bool = True,
                      diagonal: str = "principal") -> tuple[int, np.ndarray, np.ndarray]:
    """The operator L = D - W of a mesh as (n, (E, 2) edges, (E,) weights).

    Args:
        vertices: (n, 3) float64.
        faces: (F, 3) int64.
        normalise_scale: divide positions by the bounding-box diagonal first.
        diagonal: which box, see `scale_normalised`.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    if normalise_scale:
        vertices = scale_normalised(vertices, diagonal)
    edges = unique_edges(np.asarray(faces, dtype=np.int64))[0]
    return len(vertices), edges, edge_weights(vertices, edges)


def operator_saliency(n: int, edges: np.ndarray, weights: np.ndarray, *, taps: int = 9,
                      zero_tolerance: float = 1e-9, average_degenerate: bool = True,
                      degenerate_tolerance: float = 1e-8, chunk_edges: int = 1024, eigen_driver: str = "evd",
                      eigen_precision: str = "double", saliency_bits: int | None = None) -> np.ndarray:
    """(n,) s(i) = sum_j |S_ij| of the operator L = D - W given by (E, 2) edges and (E,) weights.

    Args: see `spectral_saliency`; saliency_bits: `quantise_to_max` the result to this many
    binary digits (None: as computed).
    """
    eigenvalues, basis = laplacian_eigenpairs(n, edges, weights, driver=eigen_driver, precision=eigen_precision)
    gain = spectral_gain(eigenvalues, taps=taps, zero_tolerance=zero_tolerance,
                         degenerate_tolerance=degenerate_tolerance if average_degenerate else None)
    del eigenvalues
    contribution = np.abs(edge_entries(basis, gain, edges, chunk_edges=chunk_edges) * weights)
    del basis
    saliency = (np.bincount(edges[:, 0], contribution, minlength=n)
                + np.bincount(edges[:, 1], contribution, minlength=n))
    return saliency if saliency_bits is None else quantise_to_max(saliency, saliency_bits)


def spectral_saliency(vertices: np.ndarray, faces: np.ndarray, *, taps: int = 9,
                      zero_tolerance: float = 1e-9, average_degenerate: bool = True,
                      degenerate_tolerance: float = 1e-8, normalise_scale: bool = True,
                      diagonal: str = "principal", chunk_edges: int = 1024, eigen_driver: str = "evd",
                      eigen_precision: str = "double", saliency_bits: int | None = None) -> np.ndarray:
    """Single-scale spectral saliency s (module docstring) of the mesh as given (no decimation).

    Args:
        vertices: (n, 3) float64.
        faces: (F, 3) int64.
        taps: moving-average length (the paper: 9).
        zero_tolerance: see `log_spectrum`.
        average_degenerate, degenerate_tolerance: see the module docstring.
        normalise_scale: divide positions by the bounding-box diagonal first.
        diagonal: which box, see `scale_normalised`.
        chunk_edges: edges per block when reading the edge entries of B diag(exp R) B^T.
        eigen_driver: scipy.linalg.eigh driver, "evd" (divide and conquer) or "evr" (MRRR).
        eigen_precision: "double" or "single", see `laplacian_eigenpairs`.
        saliency_bits: see `operator_saliency`.
    Returns:
        (n,) float64, >= 0.
    """
    n, edges, weights = spectral_operator(vertices, faces, normalise_scale=normalise_scale, diagonal=diagonal)
    return operator_saliency(n, edges, weights, taps=taps, zero_tolerance=zero_tolerance,
                             average_degenerate=average_degenerate, degenerate_tolerance=degenerate_tolerance,
                             chunk_edges=chunk_edges, eigen_driver=eigen_driver, eigen_precision=eigen_precision,
                             saliency_bits=saliency_bits)


def spectral_gain(eigenvalues: np.ndarray, *, taps: int = 9, zero_tolerance: float = 1e-9,
                  degenerate_tolerance: float | None = 1e-8) -> np.ndarray:
    """(n,) exp(R(f)) from the (n,) ascending eigenvalues, averaged over equal eigenvalues
    unless `degenerate_tolerance` is None (module docstring)."""
    gain = np.exp(spectral_irregularity(log_spectrum(eigenvalues, zero_tolerance=zero_tolerance), taps))
    if degenerate_tolerance is not None:
        gain = degenerate_group_mean(gain, eigenvalues, degenerate_tolerance)
    return gain


def edge_entries(basis: np.ndarray, gain: np.ndarray, edges: np.ndarray, *, chunk_edges: int = 1024) -> np.ndarray:
    """(E,) entries (B diag(gain) B^T)_ij at the (E, 2) edges, block by block (O(E n), no n x n product).

    Args:
        basis: (n, n) eigenvectors as columns; gain: (n,); edges: (E, 2).
    """
    scaled = basis * gain[None, :]
    entries = np.empty(len(edges), dtype=np.float64)
    for start in range(0, len(edges), chunk_edges):
        block = edges[start:start + chunk_edges]
        entries[start:start + chunk_edges] = np.einsum("ef,ef->e", scaled[block[:, 0]], basis[block[:, 1]])
    return entries


def adaptive_factor(vertices: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """(V,) k(v) = c / (mean length of v's edges) + 1 (paper eq. 17; c = mean edge length)."""
    lengths = np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1)
    n = len(vertices)
    degree = np.bincount(edges[:, 0], minlength=n) + np.bincount(edges[:, 1], minlength=n)
    total = np.bincount(edges[:, 0], lengths, minlength=n) + np.bincount(edges[:, 1], lengths, minlength=n)
    mean_local = np.divide(total, degree, out=np.full(n, lengths.mean()), where=degree > 0)
    return lengths.mean() / np.maximum(mean_local, 1e-12 * lengths.mean()) + 1.0


def gaussian_filter_positions(queries: np.ndarray, samples: np.ndarray, variances: np.ndarray, *,
                              cutoff: float = 2.5) -> np.ndarray:
    """Each query moved to the Gaussian-weighted mean of the samples near it.

    weight(x) = exp(-|x - q|^2 / (2 t_q)) for samples x with |x - q| <= cutoff * sqrt(t_q);
    a query with no sample in reach stays where it is.

    Args:
        queries: (Q, 3) positions to filter (the simplified mesh's vertices).
        samples: (N, 3) positions of the surface samples (the full mesh's vertices).
        variances: (Q,) t_q.
        cutoff: radius in units of sqrt(t).
    Returns:
        (Q, 3) float64.
    """
    variances = np.broadcast_to(np.asarray(variances, dtype=np.float64), (len(queries),))
    neighbours = cKDTree(samples).query_ball_point(queries, cutoff * np.sqrt(variances))
    counts = np.fromiter((len(n) for n in neighbours), dtype=np.int64, count=len(queries))
    columns = np.fromiter((j for n in neighbours for j in n), dtype=np.int64, count=int(counts.sum()))
    rows = np.repeat(np.arange(len(queries)), counts)
    d2 = np.sum((samples[columns] - queries[rows]) ** 2, axis=1)
    weight = np.exp(-d2 / (2.0 * variances[rows]))
    total = np.bincount(rows, weight, minlength=len(queries))
    out = np.array(queries, dtype=np.float64)
    for axis in range(3):
        summed = np.bincount(rows, weight * samples[columns, axis], minlength=len(queries))
        np.divide(summed, total, out=out[:, axis], where=total > 0)
    return out


@dataclass(eq=False)
class SpectralSaliency(ClassicalMethod):
    """Spectral mesh saliency of Song et al. 2014 (module docstring: equations and choices).

    Args:
        target_vertices: simplify to about this many vertices first (None: never).
        taps: moving-average length (the paper: 9).
        scales: None for single scale; else the multiples of eps^2 (the paper: (1, 2, 3, 4, 5)).
        eps_fraction: eps / bounding-box diagonal for the multi-scale filter (the paper: 0.002).
        filter_cutoff: multi-scale filter radius in units of sqrt(t).
        transfer: "barycentric" or "nearest", how values reach the full mesh.
        simplifier: `geometry.decimation.simplify` backend, "qslim" or "fast_simplification".
        zero_tolerance, average_degenerate, degenerate_tolerance, normalise_scale, diagonal,
            eigen_driver, eigen_precision, saliency_bits: see `spectral_saliency`
            (`diagonal` also sizes eps).

    `predict(mesh, memo=...)` keeps each coarse map under the content of its operator (n, edges
    and weights), the options of `operator_saliency` and this module's source (`methods.memo`):
    another mesh or option set with the same operator (an option set that differs in `transfer`
    only, a run after a change elsewhere in the code that leaves the simplification as it was)
    reads it instead of solving the eigenproblem again.

    Tolerances: a rounding difference far below the grid of `saliency_bits` can still put a
    value on the other side of a rounding boundary, one step q <= 2^(1 - saliency_bits) of the
    maximum; `invariance_tolerance` and `permutation_tolerance` are 4 such steps of the map's
    range (SP's maps reach down to about 0, so the range is about the maximum).
    """

    name = "sp"
    memoises: ClassVar[bool] = True
    # units recorded before these options existed were made without rounding (bench.robustness)
    legacy_options: ClassVar[dict] = {"saliency_bits": None}
    invariance_tolerance = 4 * 2.0 ** (1 - SALIENCY_BITS)
    permutation_tolerance = 4 * 2.0 ** (1 - SALIENCY_BITS)

    target_vertices: int | None = option(3000, optional(int))
    taps: int = option(9, int)
    scales: tuple[float, ...] | None = option(None, optional(floats))
    eps_fraction: float = option(0.002, float)
    filter_cutoff: float = option(2.5, float)
    transfer: str = option("barycentric", choices=TRANSFERS)
    zero_tolerance: float = option(1e-9, float)
    average_degenerate: bool = option(True, bool)
    degenerate_tolerance: float = option(1e-8, float)
    normalise_scale: bool = option(True, bool)
    diagonal: str = option("principal", choices=DIAGONALS)
    simplifier: str = option("qslim", choices=BACKENDS)
    eigen_driver: str = option("evd", choices=EIGEN_DRIVERS)
    eigen_precision: str = option("double", choices=EIGEN_PRECISIONS)
    saliency_bits: int | None = option(SALIENCY_BITS, optional(int))

    @property
    def invariances(self) -> tuple[str, ...]:
        """Rigid motion needs the principal box, uniform scale the normalisation by its diagonal."""
        return (("rigid",) if self.diagonal == "principal" else ()) + ("translation",) + (
            ("scale",) if self.normalise_scale else ())

    @property
    def vertex_order_dependence(self) -> str:
        if self.simplifier == "fast_simplification" and self.target_vertices is not None:
            return "fast-simplification's edge collapses depend on the vertex order"
        return ""

    def spectral_options(self) -> dict:
        """The options `operator_saliency` takes: with the operator, all the coarse map depends on."""
        return {"taps": self.taps, "zero_tolerance": self.zero_tolerance,
                "average_degenerate": self.average_degenerate, "degenerate_tolerance": self.degenerate_tolerance,
                "eigen_driver": self.eigen_driver, "eigen_precision": self.eigen_precision,
                "saliency_bits": self.saliency_bits}

    def _saliency(self, vertices: np.ndarray, faces: np.ndarray, memo: Memo | None = None) -> np.ndarray:
        """(n,) single-scale map of the mesh as given; through `memo` when one is lent."""
        n, edges, weights = spectral_operator(vertices, faces, normalise_scale=self.normalise_scale,
                                              diagonal=self.diagonal)
        options = self.spectral_options()

        def compute() -> dict:
            return {"saliency": operator_saliency(n, edges, weights, **options)}

        if memo is None:
            return compute()["saliency"]
        key = {"operator": "sp_operator_saliency", "n": n, "edges": array_digest(edges),
               "weights": array_digest(weights), "options": options, "code": source_digest(sys.modules[__name__])}
        return np.asarray(memo.get_or_compute(key, compute)["saliency"], dtype=np.float64)

    def coarse_mesh(self, mesh: Mesh) -> Mesh:
        """The mesh the spectrum is taken on (simplified, or `mesh` itself)."""
        if self.target_vertices is None:
            return mesh
        return simplify(mesh, self.target_vertices, backend=self.simplifier)

    def multiscale_saliency(self, coarse: Mesh, full: Mesh, memo: Memo | None = None) -> np.ndarray:
        """(V_s,) sum over scales of |s(M_kt) - s(M_t)| on the coarse mesh (module docstring)."""
        eps = self.eps_fraction * box_diagonal(full.vertices, self.diagonal)
        k = adaptive_factor(coarse.vertices, coarse.edges)
        total = np.zeros(coarse.n_vertices, dtype=np.float64)
        assert self.scales is not None
        for scale in self.scales:
            t = scale * eps**2
            fine = gaussian_filter_positions(coarse.vertices, full.vertices, np.full(coarse.n_vertices, t),
                                             cutoff=self.filter_cutoff)
            wide = gaussian_filter_positions(coarse.vertices, full.vertices, k * t, cutoff=self.filter_cutoff)
            total += np.abs(self._saliency(wide, coarse.faces, memo) - self._saliency(fine, coarse.faces, memo))
        return total

    def to_full(self, coarse: Mesh, full: Mesh, values: np.ndarray) -> np.ndarray:
        """(V_s,) values on the coarse mesh -> (V,) on the full mesh."""
        if coarse is full:
            return values
        if self.transfer == "nearest":
            return values[nearest_vertex_map(full.vertices, coarse)]
        return np.asarray(barycentric_transfer(full.vertices, coarse) @ values)

    def predict(self, mesh: Mesh, *, memo: Memo | None = None) -> np.ndarray:
        """(V,) map of `mesh`; each coarse map read from or kept in `memo` when one is lent."""
        coarse = self.coarse_mesh(mesh)
        if self.scales is None:
            values = self._saliency(coarse.vertices, coarse.faces, memo)
        else:
            values = self.multiscale_saliency(coarse, mesh, memo)
        return self.full_map(coarse, mesh, values)

    def full_map(self, coarse: Mesh, full: Mesh, values: np.ndarray) -> np.ndarray:
        """(V,) the map of `full` from the (V_s,) map of `coarse`: transferred, non-finite values
        set to 0, and rounded onto the grid of `saliency_bits` again (the transfer's closest points
        move in their last bits with the CPU too)."""
        out = self.to_full(coarse, full, values)
        out = np.where(np.isfinite(out), out, 0.0)
        return out if self.saliency_bits is None else quantise_to_max(out, self.saliency_bits)
