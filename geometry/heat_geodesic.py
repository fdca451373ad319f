"""The heat method for geodesic distance, many sources per solve.

Crane, Weischedel and Wardetzky, "Geodesics in Heat" (TOG 2013), Algorithm 1: for a source
vertex s,

    (M + t L) u = delta_s                  (eq. 1: one backward-Euler step of heat flow)
    X = -grad u / |grad u|                 (per face)
    L phi = div X                          (eq. 2: the Poisson problem), phi(s) = 0,

on the robust operators of Sharp and Crane, "A Laplacian for Nonmanifold Triangle Meshes"
(SGP 2020): edge lengths mollified (section 4.5, relative factor 1e-5 of the mean edge) and
flipped to an intrinsic Delaunay triangulation (libigl), whose cotan weights are all >= 0. M
is the lumped (barycentric) mass, L the cotan Laplacian (positive semidefinite), t = t_coef h^2
with h the mean intrinsic edge length; the same choices as potpourri3d's
`MeshHeatMethodDistanceSolver(use_robust=True)`, which solves one source at a time.

Here both systems are factored once (CHOLMOD through cholespy) and solved for a block of
sources at once; the per-face normalisation and the divergence are sparse-dense products over
halfedges. Everything is intrinsic: for the halfedge a -> b of a face with cotan weight
c = cot(opposite angle) / 2, and u linear on the face,

    area * |grad u|^2 = sum_halfedges c (u_b - u_a)^2,
    (div X)_a += c (u_b - u_a) / |grad u|,   (div X)_b -= c (u_b - u_a) / |grad u|,

so no face is laid out in the plane.

Two departures from the one-source solver, both for large meshes:
- The heat kernel of one backward-Euler step decays like exp(-r / sqrt(t)); at t = h^2 a plain
  unit source underflows to exactly 0 about 700 edges away, where the normalised gradient is
  undefined (a 1.31M-face sphere failed the guard this way). The right-hand side is scaled so that
  u <= HEAT_PEAK (the maximum principle of the M-matrix M + tL bounds u by the source's value
  over its mass), each face's differences are normalised by their largest magnitude before
  squaring, and t is raised where needed so that the longest edge path within a component
  (a double Dijkstra sweep) is at most HEAT_DECAY_RANGE sqrt(t).
- The Poisson problem is made definite by pinning one vertex of each component (exact: a
  divergence sums to zero on every component) instead of potpourri3d's L + 1e-6 I, whose shift
  damps the lowest modes of a long or large mesh: on a tube 3,000 edges long it stops the
  distances at 60% of the length.
- Lengths are computed in units of the power of two nearest the mean input edge (an exact
  scaling: the flips are those of the unscaled mesh), so the scaled heat neither overflows nor
  underflows whatever units the mesh comes in.

Where the intrinsic Delaunay triangulation is not unique (cocircular quads, e.g. the cells of a
UV grid), the heat step and the Poisson matrix are the same whichever diagonal is taken, but
the per-face normalised gradient is not; this is where the fields differ from potpourri3d's
(docs/geodesics.md gives the measured differences).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse
from scipy.sparse.csgraph import connected_components as graph_components
from scipy.sparse.csgraph import dijkstra

# [suite choice] Sharp and Crane (2020) section 4.5: mollify so every triangle inequality holds
# by 1e-5 of the mean edge length (potpourri3d's robust heat solver uses the same factor)
MOLLIFY_FACTOR = 1e-5
# the scaled source value bounds the heat field from above; far below it, fields lose precision
HEAT_PEAK = 1e290
# [suite choice] in units of sqrt(t): u ~ exp(-r / sqrt(t)) stays above 1e-290 (full double
# precision) up to r = ln(1e580) = 1335 sqrt(t); 1,100 leaves a margin for the discrete decay
HEAT_DECAY_RANGE = 1100.0
# working memory of one block of sources, in doubles per halfedge and source
_BLOCK_BYTES = 2 ** 27
# CHOLMOD's triangular solves take right-hand sides four at a time with a kernel whose rounding
# differs from its one-, two- and three-column kernels (those agree with one another); solving
# at most three at a time gives every field the bits of the same field solved alone
_SOLVE_COLUMNS = 3


def halfedge_endpoints(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(3F,) tails and (3F,) tips of the halfedges opposite corners 0, 1, 2 of every face:
    halfedge 3f + c runs from faces[f, c + 1] to faces[f, c + 2] (indices mod 3)."""
    faces = np.asarray(faces)
    return faces[:, [1, 2, 0]].ravel(), faces[:, [2, 0, 1]].ravel()


def supports_mesh(faces: np.ndarray) -> bool:
    """Whether the intrinsic flips apply: no face repeats a vertex, and every directed edge
    occurs once (the mesh is edge-manifold and consistently oriented)."""
    faces = np.asarray(faces, dtype=np.int64)
    if len(faces) == 0:
        return False
    if np.any((faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 2] == faces[:, 0])):
        return False
    tails, tips = halfedge_endpoints(faces)
    directed = tails * (int(faces.max()) + 1) + tips
    return len(np.unique(directed)) == len(directed)


def mollified_lengths(lengths: np.ndarray, mean_edge: float,
                      factor: float = MOLLIFY_FACTOR) -> tuple[np.ndarray, float]:
    """(F, 3) lengths (opposite each corner) plus the smallest eps with l_i + l_j >= l_k + delta
    in every face, delta = factor * mean_edge (Sharp and Crane 2020, eq. 13); returns (lengths, eps)."""
    delta = factor * mean_edge
    slack = lengths - np.roll(lengths, 1, axis=1) - np.roll(lengths, 2, axis=1) + delta
    eps = max(0.0, float(slack.max()))
    return lengths + eps, eps


@dataclass(frozen=True)
class IntrinsicTriangulation:
    """Faces and edge lengths of a triangulation of the mesh's vertices.

    faces: (F, 3) vertex ids (an intrinsic face may repeat a vertex, two faces may share two
    edges); lengths: (F, 3) length of the edge opposite each corner; mean_edge: the mean over
    edges (each edge once)."""
    faces: np.ndarray
    lengths: np.ndarray
    mean_edge: float


def intrinsic_delaunay(vertices: np.ndarray, faces: np.ndarray, *, robust: bool = True) -> IntrinsicTriangulation:
    """The mollified intrinsic Delaunay triangulation (robust) or the input triangulation."""
    import igl

    faces = np.ascontiguousarray(faces, dtype=np.int64)
    lengths = igl.edge_lengths(np.ascontiguousarray(vertices, dtype=np.float64), faces)
    if not robust:
        return IntrinsicTriangulation(faces, lengths, _mean_unique_edge(faces, lengths))
    lengths, _ = mollified_lengths(lengths, _mean_unique_edge(faces, lengths))
    flipped_lengths, flipped_faces, _, unique_edges, edge_map, _ = igl.intrinsic_delaunay_triangulation(lengths, faces)
    per_edge = np.zeros(len(unique_edges))
    per_edge[np.asarray(edge_map).ravel()] = np.asarray(flipped_lengths).T.ravel()
    return IntrinsicTriangulation(np.asarray(flipped_faces), np.asarray(flipped_lengths), float(per_edge.mean()))


def _mean_unique_edge(faces: np.ndarray, lengths: np.ndarray) -> float:
    tails, tips = halfedge_endpoints(faces)
    keys = np.minimum(tails, tips) * (int(faces.max()) + 1) + np.maximum(tails, tips)
    _, first = np.unique(keys, return_index=True)
    return float(lengths.ravel()[first].mean())


def cotan_weights(lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(3F,) halfedge weights cot(opposite angle) / 2 and (F,) face areas (Heron), from (F, 3)
    lengths opposite each corner: cot of the angle at corner c is (l_a^2 + l_b^2 - l_c^2) / (4 area)."""
    # Kahan's stable form of Heron's formula, with the lengths sorted descending
    s = -np.sort(-lengths, axis=1)
    x, y, z = s[:, 0], s[:, 1], s[:, 2]
    product = (x + (y + z)) * (z - (x - y)) * (z + (x - y)) * (x + (y - z))
    area = 0.25 * np.sqrt(np.maximum(product, 0.0))
    squared = lengths ** 2
    cot = (np.roll(squared, -1, axis=1) + np.roll(squared, -2, axis=1) - squared) / (4.0 * area[:, None])
    return 0.5 * cot.ravel(), area


def edge_graph_extent(vertices: np.ndarray, faces: np.ndarray) -> float:
    """The longest distance over the edges within one component, by a double sweep: Dijkstra
    from one vertex of each component, then from the farthest vertex it reached (exact on a
    path or a tube, and at least half the true diameter anywhere; edge paths are no shorter
    than geodesics, which covers most of the difference)."""
    tails, tips = halfedge_endpoints(faces)
    n = len(vertices)
    weights = np.linalg.norm(vertices[tips] - vertices[tails], axis=1)
    graph = scipy.sparse.coo_matrix((weights, (tails, tips)), shape=(n, n)).tocsr()
    _, labels = graph_components(graph, directed=False)
    _, first = np.unique(labels, return_index=True)
    reach = dijkstra(graph, directed=False, indices=first)
    reach[~np.isfinite(reach)] = -1.0
    far = dijkstra(graph, directed=False, indices=np.argmax(reach, axis=1))
    return float(np.max(np.where(np.isfinite(far), far, 0.0)))


def pinned(laplacian: scipy.sparse.spmatrix, pins: np.ndarray) -> scipy.sparse.csr_matrix:
    """(V, V) the Laplacian with the rows and columns of `pins` replaced by the identity's:
    positive definite when there is one pin per component. With a zero right-hand side at the
    pins this solves L phi = b exactly up to a constant per component, wherever b sums to zero
    on every component (a divergence does)."""
    keep = np.ones(laplacian.shape[0])
    keep[pins] = 0.0
    mask = scipy.sparse.diags(keep)
    return (mask @ laplacian @ mask + scipy.sparse.diags(1.0 - keep)).tocsr()


def _solve_columns(factor, rhs: np.ndarray) -> np.ndarray:
    """(n, k) solution of factor x = rhs, at most `_SOLVE_COLUMNS` columns per CHOLMOD call, so
    each column's bits do not depend on which other columns share the call."""
    out = np.empty_like(rhs)
    for start in range(0, rhs.shape[1], _SOLVE_COLUMNS):
        chunk = np.ascontiguousarray(rhs[:, start:start + _SOLVE_COLUMNS])
        solved = np.zeros_like(chunk)
        factor.solve(chunk, solved)
        out[:, start:start + chunk.shape[1]] = solved
    return out


def _cholesky(matrix: scipy.sparse.spmatrix):
    import cholespy

    coo = scipy.sparse.coo_matrix(matrix)
    return cholespy.CholeskySolverD(coo.shape[0], coo.row.astype(np.int32), coo.col.astype(np.int32),
                                    np.ascontiguousarray(coo.data, dtype=np.float64), cholespy.MatrixType.COO)


class BatchedHeatSolver:
    """Heat-method distances from many vertex sources on one mesh (module docstring).

    Args:
        vertices: (V, 3) positions; faces: (F, 3) vertex ids of an edge-manifold, consistently
            oriented mesh (`supports_mesh`).
        t_coef: diffusion time as a multiple of the mean intrinsic edge length squared (raised
            where the far field would underflow; `t_coef_used`).
        robust: the mollified intrinsic Delaunay operators (True) or the input triangulation's.
    """

    name = "batched"

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, *, t_coef: float = 1.0, robust: bool = True) -> None:
        vertices = np.asarray(vertices, dtype=np.float64)
        faces = np.asarray(faces, dtype=np.int64)
        if not supports_mesh(faces):
            raise ValueError("the batched heat method needs an edge-manifold, consistently oriented mesh "
                             "without degenerate index triples")
        n = len(vertices)
        self.n_vertices = n
        tails, tips = halfedge_endpoints(faces)
        mean_edge = _mean_unique_edge(faces, np.linalg.norm(vertices[tips] - vertices[tails], axis=1).reshape(-1, 3))
        # a power of two, so that scaling is exact and the flips are those of the unscaled mesh
        self.unit = float(2.0 ** np.round(np.log2(mean_edge))) if mean_edge > 0 else 1.0
        local = vertices / self.unit
        triangulation = intrinsic_delaunay(local, faces, robust=robust)
        self.tails, self.tips = halfedge_endpoints(triangulation.faces)
        self.weights, self.areas = cotan_weights(triangulation.lengths)
        extent = edge_graph_extent(local, faces)
        self.t_coef = t_coef
        self.t = max(t_coef * triangulation.mean_edge ** 2, (extent / HEAT_DECAY_RANGE) ** 2)
        self.t_coef_used = self.t / triangulation.mean_edge ** 2
        mass = np.bincount(triangulation.faces.ravel(), weights=np.repeat(self.areas / 3.0, 3), minlength=n)
        self.mass = np.where(mass > 0, mass, 1.0)  # a vertex on no face keeps its own value
        difference = self._difference_operator(n)
        laplacian = (difference.T @ scipy.sparse.diags(self.weights) @ difference).tocsr()
        self._heat = _cholesky(scipy.sparse.diags(self.mass) + self.t * laplacian)
        self._pin_ids = self._pins(laplacian)
        self._poisson = _cholesky(pinned(laplacian, self._pin_ids))
        self._difference = difference
        self._divergence = difference.T.tocsr()
        self._negative_weights = -self.weights.reshape(-1, 3, 1)
        self._block = int(np.clip(_BLOCK_BYTES // (8 * 6 * len(self.tails)), 1, 64))

    def _pins(self, laplacian: scipy.sparse.csr_matrix) -> np.ndarray:
        """(C,) the first vertex of each connected component (a vertex on no face is its own)."""
        _, labels = graph_components(laplacian, directed=False)
        _, first = np.unique(labels, return_index=True)
        return first

    def _difference_operator(self, n: int) -> scipy.sparse.csr_matrix:
        """(3F, V) u -> u[tip] - u[tail] per halfedge."""
        rows = np.arange(len(self.tails))
        return scipy.sparse.csr_matrix(
            (np.r_[np.ones(len(rows)), -np.ones(len(rows))], (np.r_[rows, rows], np.r_[self.tips, self.tails])),
            shape=(len(rows), n))

    def distances(self, sources: np.ndarray) -> np.ndarray:
        """(S, V) distances from each source vertex (0 at the source; vertices in another
        component get meaningless values, as from the one-source solver). Each field has the
        bits of the same field solved alone, whatever block it is solved in (`_solve_columns`;
        four columns per CHOLMOD call would move them by up to 6e-13 relative), so a result
        never depends on which fields a run happened to ask for together; the same calls give
        the same bits on every CPU (cholespy ships the reference BLAS, which has no CPU
        dispatch)."""
        sources = np.asarray(sources, dtype=np.int64).ravel()
        out = np.empty((len(sources), self.n_vertices))
        for start in range(0, len(sources), self._block):
            block = sources[start:start + self._block]
            out[start:start + len(block)] = self._solve_block(block)
        return out

    def _solve_block(self, sources: np.ndarray) -> np.ndarray:
        count = len(sources)
        rhs = np.zeros((self.n_vertices, count))
        rhs[sources, np.arange(count)] = HEAT_PEAK * self.mass[sources]
        heat = _solve_columns(self._heat, rhs)
        differences = self._difference @ heat  # (3F, S): u_tip - u_tail
        per_face = differences.reshape(-1, 3, count)
        magnitude = np.abs(per_face)
        # the largest of a face's three, as max(axis=1) gives it, without numpy's slow short-axis reduction
        largest = np.maximum(np.maximum(magnitude[:, 0], magnitude[:, 1]), magnitude[:, 2])[:, None, :]
        per_face /= np.where(largest > 0, largest, 1.0)  # where 0, all three are 0 and stay so
        # -c (u_tip - u_tail) / |grad u|, with the divergence's sign folded into the weights
        weighted = per_face * self._negative_weights
        # an explicit sum: einsum's order of summation depends on the block's width
        gradient_sq = weighted[:, 0] * per_face[:, 0]
        gradient_sq += weighted[:, 1] * per_face[:, 1]
        gradient_sq += weighted[:, 2] * per_face[:, 2]
        gradient_sq /= -self.areas[:, None]
        positive = gradient_sq > 0
        inverse_norm = np.where(positive, 1.0 / np.sqrt(np.where(positive, gradient_sq, 1.0)), 0.0)
        weighted *= inverse_norm[:, None, :]
        divergence = self._divergence @ weighted.reshape(-1, count)
        divergence[self._pin_ids] = 0.0
        potential = _solve_columns(self._poisson, divergence)
        potential -= potential[sources, np.arange(count)]
        return potential.T * self.unit
