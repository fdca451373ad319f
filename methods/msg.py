"""MSG: Lee, Varshney, Jacobs, "Mesh Saliency", SIGGRAPH 2005 (ACM TOG 24(3)), section 3.

Per vertex v, with C the mean curvature (`geometry.mean_curvature`, Meyer et al. 2003 as in
the paper):

    G(v, s) = sum_{x in N(v, 2s)} C(x) exp(-|x - v|^2 / (2 s^2)) / sum_{x in N(v, 2s)} exp(...)
                                                                               (paper eq. 1)
    N(v, r) = {x vertex : |x - v| <= r}        (Euclidean ball, v itself included)
    S_i(v) = |G(v, s_i) - G(v, 2 s_i)|                                         (paper eq. 2)
    s_i in {2, 3, 4, 5, 6} * eps,  eps = 0.003 * bounding-box diagonal

Non-linear suppression (paper section 3, after Itti et al. 1998): each S_i is normalised to
[0, 1], then multiplied by (M_i - m_i)^2 with M_i its maximum (1 after normalisation) and m_i
the mean of its local maxima other than the global maximum. The final map is sum_i of the
suppressed S_i.

What the paper leaves open, and what this module does [suite choices, all parameters]:
- the bounding box: aligned with the principal axes (`diagonal="principal"`,
  `geometry.decimation.principal_box_diagonal`), so that eps, and the map, do not change
  when the mesh is rotated; `diagonal="axis_aligned"` is the literal axis-aligned box;
- normalisation to the fixed range: min-max, (S - min S) / (max S - min S); a constant
  level becomes 0;
- local maximum: a vertex whose value is >= every one-ring (edge) neighbour's and > at least
  one of them (so the inside of a flat plateau does not count), both up to a tie tolerance of
  1e-9 on the normalised level (`tie_tolerance`); the global maximum excluded is the single
  vertex `argmax` picks; with no local maximum left, m = 0;
- the ball is Euclidean, over vertices (not area-weighted), so it can reach across thin
  parts and between components, as in the paper;
- C is the signed mean curvature (`absolute_curvature=False`); the boundary treatment of C is
  `geometry.mean_curvature`'s (boundary vertices take the mean of interior neighbours).

Computation of G: one KD-tree `query_pairs` at the largest radius (2 * 2 * 6 eps = 0.072 *
diagonal) lists every unordered vertex pair within it once, as a (P, 2) int64 array (16 bytes
a pair; the only array that grows with P). The pairs are then processed in chunks of 2^20:
within a chunk they are bucketed by the smallest cut-off radius that contains them and
ordered by bucket, so the pairs inside the ball of any scale are a prefix; each of the 8
distinct scales costs one exp and four `bincount`s over its prefix, in both directions of
each pair. So one neighbour search serves all scales, the work per scale is proportional to
its ball, and no V x V matrix, dense or sparse, is built. Measured on 2 shared cores, whole
method: rocker-arm (10k vertices, 1.2M pairs) 0.25 s; a 25k-vertex mesh (7.9M pairs) 1.1 s
(2 s under heavy load); a 41k icosphere (13M pairs) 1.7 s.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from geometry.decimation import DIAGONALS, box_diagonal
from geometry.mean_curvature import mean_curvature
from geometry.mesh import Mesh
from geometry.smoothing import vertex_adjacency
from methods.base import ClassicalMethod, floats, option

PAIR_BLOCK_POINTS = 4096  # points per block of neighbour pairs when they are generated in blocks
MAX_PAIR_BYTES = 1 << 30  # neighbour pairs (and their temporaries) held at once, at most


def neighbour_pairs(points: np.ndarray, radius: float) -> np.ndarray:
    """Every unordered pair of distinct points at distance <= radius, once (cKDTree).

    Args:
        points: (N, 3) float64.
        radius: ball radius.
    Returns:
        (P, 2) int64 index pairs with i < j.
    """
    return cKDTree(points).query_pairs(float(radius), output_type="ndarray")


def neighbour_pair_blocks(points: np.ndarray, radius: float, *, block: int | None = None,
                          max_bytes: int | None = None):
    """`neighbour_pairs` in pieces when all of them would not fit in `max_bytes`: then, for each
    block of `block` consecutive points i, the (P_b, 2) pairs (i, j) with j > i, so that memory
    is bounded by one block's pairs (a 327k-face mesh has about 3e8 pairs at MSG's largest
    radius: 16 GB resident before; 1.35 GB now). Below the bound, one `query_pairs` call, which
    is 1.6x faster than the blocks (2.0 s against 3.3 s for MSG on 41k vertices)."""
    block = PAIR_BLOCK_POINTS if block is None else block
    max_bytes = MAX_PAIR_BYTES if max_bytes is None else max_bytes
    tree = cKDTree(points)
    n_pairs = (int(tree.count_neighbors(tree, float(radius))) - len(points)) // 2
    if n_pairs * 16 * 4 <= max_bytes:  # the pairs and the chunk temporaries built from them
        yield tree.query_pairs(float(radius), output_type="ndarray")
        return
    for start in range(0, len(points), block):
        rows = cKDTree(points[start:start + block]).sparse_distance_matrix(tree, float(radius),
                                                                            output_type="ndarray")
        i = rows["i"].astype(np.int64) + start
        j = rows["j"].astype(np.int64)
        keep = j > i
        yield np.stack([i[keep], j[keep]], axis=1)


def _squared_lengths(columns: list[np.ndarray], i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """(C,) |p_i - p_j|^2 from the (N,) coordinate columns, one coordinate at a time."""
    d2 = np.zeros(len(i), dtype=np.float64)
    for column in columns:
        delta = column[i]
        delta -= column[j]
        delta *= delta
        d2 += delta
    return d2


def _accumulate_chunk(columns: list[np.ndarray], values: np.ndarray, pairs: np.ndarray,
                      sigmas: np.ndarray, radii_squared: np.ndarray,
                      numerators: np.ndarray, denominators: np.ndarray) -> None:
    """Add one chunk of pairs (both directions) to the weighted sums of every scale, in place.

    Args:
        columns: the three (N,) coordinate columns; values: (N,); pairs: (C, 2) int64.
        sigmas, radii_squared: (S,) increasing scales and squared cut-off radii.
        numerators, denominators: (S, N) running sums.
    """
    n = len(values)
    i, j = np.ascontiguousarray(pairs[:, 0]), np.ascontiguousarray(pairs[:, 1])
    d2 = _squared_lengths(columns, i, j)
    # Bucket k: inside radius k, outside radius k - 1 (pairs beyond the last radius, possible
    # by rounding, get bucket S and are never used). Ordered by bucket, the pairs within
    # radius k are the prefix [:ends[k]].
    bucket = np.zeros(len(d2), dtype=np.int8 if len(radii_squared) < 127 else np.int32)
    for radius_squared in radii_squared:
        bucket += d2 > radius_squared
    order = np.argsort(bucket, kind="stable")
    ends = np.cumsum(np.bincount(bucket, minlength=len(sigmas) + 1))[:len(sigmas)]
    i, j, d2 = i[order], j[order], d2[order]
    value_i, value_j = values[i], values[j]
    for k, sigma in enumerate(sigmas):
        end = ends[k]
        weight = d2[:end] * (-0.5 / sigma**2)
        np.exp(weight, out=weight)
        denominators[k] += np.bincount(i[:end], weight, minlength=n)
        denominators[k] += np.bincount(j[:end], weight, minlength=n)
        numerators[k] += np.bincount(i[:end], weight * value_j[:end], minlength=n)
        numerators[k] += np.bincount(j[:end], weight * value_i[:end], minlength=n)


def gaussian_weighted_averages(points: np.ndarray, values: np.ndarray, sigmas, *,
                               cutoff: float = 2.0, chunk_pairs: int = 1 << 20) -> np.ndarray:
    """G(v, s) of Lee et al. 2005, eq. 1, for several scales s at once.

    Args:
        points: (N, 3) float64 vertex positions.
        values: (N,) float64 field (the mean curvature in MSG).
        sigmas: (S,) positive Gaussian scales.
        cutoff: ball radius in units of s (the paper: 2).
        chunk_pairs: pairs processed at a time (bounds the temporaries; no effect on the result
            beyond summation order). Pairs are generated block by block
            (`neighbour_pair_blocks`), so memory does not grow with the total pair count.
    Returns:
        (S, N) float64: row k is G(., sigmas[k]).
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    values = np.ascontiguousarray(values, dtype=np.float64)
    sigmas = np.asarray(sigmas, dtype=np.float64).reshape(-1)
    if np.any(sigmas <= 0):
        raise ValueError(f"sigmas must be positive, got {sigmas.tolist()}")
    distinct, which = np.unique(sigmas, return_inverse=True)
    radii_squared = (cutoff * distinct) ** 2
    numerators = np.tile(values, (len(distinct), 1))  # the centre vertex, weight 1
    denominators = np.ones((len(distinct), len(values)))
    columns = [np.ascontiguousarray(points[:, axis]) for axis in range(points.shape[1])]
    for pairs in neighbour_pair_blocks(points, cutoff * distinct[-1]):
        for start in range(0, len(pairs), chunk_pairs):
            _accumulate_chunk(columns, values, pairs[start:start + chunk_pairs], distinct, radii_squared,
                              numerators, denominators)
    return (numerators / denominators)[which]


def gaussian_weighted_average(points: np.ndarray, values: np.ndarray, sigma: float, *,
                              cutoff: float = 2.0) -> np.ndarray:
    """G(v, sigma) of Lee et al. 2005, eq. 1: (N, 3), (N,) -> (N,). See `gaussian_weighted_averages`."""
    return gaussian_weighted_averages(points, values, [sigma], cutoff=cutoff)[0]


def minmax_normalise(values: np.ndarray, *, atol: float = 0.0) -> np.ndarray:
    """(V,) -> (V,) in [0, 1]; a field whose range is <= atol (constant) becomes 0."""
    low, high = float(values.min()), float(values.max())
    if not high - low > atol:
        return np.zeros_like(values, dtype=np.float64)
    return (values - low) / (high - low)


def local_maxima(values: np.ndarray, adjacency: sp.csr_matrix, *, tolerance: float = 0.0) -> np.ndarray:
    """(V,) bool: value >= every one-ring neighbour's and > at least one (module docstring).

    Comparisons are made with a tolerance, value >= max(neighbours) - tolerance and
    value > min(neighbours) + tolerance, so that values equal up to rounding count as ties
    (and a rigid motion, which changes the rounding, does not change the set).

    Args:
        values: (V,) float64.
        adjacency: (V, V) CSR 0/1 one-ring adjacency without the diagonal.
        tolerance: absolute tie tolerance.
    """
    adjacency = sp.csr_matrix(adjacency)
    counts = np.diff(adjacency.indptr)
    has = counts > 0
    neighbour_values = values[adjacency.indices]
    starts = adjacency.indptr[:-1][has]
    highest = np.full(len(values), -np.inf)
    lowest = np.full(len(values), np.inf)
    highest[has] = np.maximum.reduceat(neighbour_values, starts)
    lowest[has] = np.minimum.reduceat(neighbour_values, starts)
    return has & (values >= highest - tolerance) & (values > lowest + tolerance)


def suppress(level: np.ndarray, adjacency: sp.csr_matrix, *, atol: float = 0.0,
             tie_tolerance: float = 1e-9) -> np.ndarray:
    """The paper's non-linear suppression of one level (module docstring).

    Args:
        level: (V,) saliency S_i.
        adjacency: (V, V) CSR one-ring adjacency.
        atol: a level whose range is <= atol counts as constant (becomes 0).
        tie_tolerance: `local_maxima` tolerance on the normalised level.
    Returns:
        (V,) normalised S_i times (M - m)^2.
    """
    normalised = minmax_normalise(level, atol=atol)
    maxima = local_maxima(normalised, adjacency, tolerance=tie_tolerance)
    maxima[int(np.argmax(normalised))] = False
    global_max = float(normalised.max())
    mean_local_max = float(normalised[maxima].mean()) if maxima.any() else 0.0
    return normalised * (global_max - mean_local_max) ** 2


@dataclass(eq=False)
class MeshSaliency(ClassicalMethod):
    """Mesh saliency of Lee, Varshney, Jacobs 2005 (module docstring: equations and choices).

    Args:
        scale_factors: s_i / eps, the paper's (2, 3, 4, 5, 6).
        eps_fraction: eps / bounding-box diagonal, the paper's 0.003.
        surround_factor: the surround scale is this times s_i (the paper: 2).
        cutoff: Gaussian cut off at this many s (the paper: 2).
        suppression: apply the non-linear suppression (False: plain sum of min-max
            normalised levels, for ablation).
        absolute_curvature: use |C| instead of the signed mean curvature.
        curvature_boundary: boundary mode of `geometry.mean_curvature.mean_curvature`.
        diagonal: "principal" (rotation-invariant box) or "axis_aligned" (the literal box).
        flat_tolerance: a level whose range is <= flat_tolerance / diagonal counts as
            constant and contributes 0 (a planar mesh has C = 0 up to rounding, and min-max
            normalising rounding noise would invent saliency).
        tie_tolerance: see `local_maxima` (on levels normalised to [0, 1]).
    """

    name = "msg"

    scale_factors: tuple[float, ...] = option((2.0, 3.0, 4.0, 5.0, 6.0), floats)
    eps_fraction: float = option(0.003, float)
    surround_factor: float = option(2.0, float)
    cutoff: float = option(2.0, float)
    suppression: bool = option(True, bool)
    absolute_curvature: bool = option(False, bool)
    curvature_boundary: str = "interior_mean"
    diagonal: str = option("principal", choices=DIAGONALS)
    flat_tolerance: float = option(1e-9, float)
    tie_tolerance: float = option(1e-9, float)

    @property
    def invariances(self) -> tuple[str, ...]:
        """Rigid motion only with the principal box: the axis-aligned box, and so eps, turns
        with the mesh."""
        return ("rigid", "translation", "scale") if self.diagonal == "principal" else ("translation", "scale")

    def size(self, mesh: Mesh) -> float:
        """The bounding-box diagonal that eps is a fraction of."""
        return box_diagonal(mesh.vertices, self.diagonal)

    def curvature(self, mesh: Mesh) -> np.ndarray:
        """(V,) the field C that is averaged."""
        values = mean_curvature(mesh.vertices, mesh.faces, boundary=self.curvature_boundary)
        return np.abs(values) if self.absolute_curvature else values

    def levels(self, mesh: Mesh) -> np.ndarray:
        """(L, V) the level saliencies S_i = |G(s_i) - G(surround_factor * s_i)| before suppression."""
        eps = self.eps_fraction * self.size(mesh)
        centre = np.asarray(self.scale_factors) * eps
        averages = gaussian_weighted_averages(mesh.vertices, self.curvature(mesh),
                                              np.concatenate([centre, self.surround_factor * centre]),
                                              cutoff=self.cutoff)
        return np.abs(averages[:len(centre)] - averages[len(centre):])

    def predict(self, mesh: Mesh) -> np.ndarray:
        adjacency = vertex_adjacency(mesh)
        atol = self.flat_tolerance / self.size(mesh)
        total = np.zeros(mesh.n_vertices, dtype=np.float64)
        for level in self.levels(mesh):
            total += (suppress(level, adjacency, atol=atol, tie_tolerance=self.tie_tolerance)
                      if self.suppression
                      else minmax_normalise(level, atol=atol))
        return np.where(np.isfinite(total), total, 0.0)
