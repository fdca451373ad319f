"""Geodesic distances as shortest paths through Steiner points on the edges.

Lanthier, Maheshwari and Sack, "Approximating weighted shortest paths on polyhedral
surfaces", SoCG 1997 (and Aleksandrov, Maheshwari and Sack, J. ACM 2005): place points on
every edge, connect every two points that lie on a common face but not on a common edge by
the straight segment through the face, and run Dijkstra on that graph. Every graph path is a
path on the surface, so the distances are upper bounds of the exact geodesic distances
(never below them, and so never below the Euclidean distance), and they converge to them as
the points get denser. Unlike the heat method, the error does not depend on the shape of the
triangles, only on the spacing of the points along the edges: a long edge simply gets more
points. [suite choice: `geometry.geodesic.STEINER_POINTS_PER_MEDIAN_EDGE` and
`MAX_POINTS_PER_EDGE`, measured in docs/geodesics.md]

Dijkstra is scipy's (`scipy.sparse.csgraph.dijkstra`, C), batched over sources and stopped at
a distance `limit` when the caller needs distances only up to a radius.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

# [suite choice] a cap for very long edges: on the 100:1 band triangles of a 56k-face UV
# capsule, 32 and 64 points give the same error within 0.25 sqrt(area) of the source
# (0.0048 sqrt(area)) but 64 builds a 40% larger graph (8.2M against 5.9M entries); only the
# far field, which the protocol never reads, gets worse (max 0.16 against 0.075)
MAX_POINTS_PER_EDGE = 32
# working memory: segments per block of length computations, bytes of one Dijkstra output
_LENGTH_BLOCK = 2 ** 22
_DIJKSTRA_BYTES = 2 ** 28


def _ragged_ranges(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For counts (N,): owner (sum,) index of each item's row and rank (sum,) its position in the row."""
    owner = np.repeat(np.arange(len(counts)), counts)
    rank = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
    return owner, rank


class SteinerGraph:
    """The Steiner-point graph of a triangle mesh.

    Args:
        vertices: (V, 3) float64.
        faces: (F, 3) int64.
        spacing: largest distance between consecutive points on an edge; an edge of length l
            gets ceil(l / spacing) - 1 interior points (at most MAX_POINTS_PER_EDGE).
    Attributes:
        graph: (N, N) symmetric CSR of segment lengths, N = V + number of Steiner points; the
            first V nodes are the mesh vertices.
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, *, spacing: float) -> None:
        vertices = np.asarray(vertices, dtype=np.float64)
        faces = np.asarray(faces, dtype=np.int64)
        self.n_vertices = n = len(vertices)
        # face edge t joins corners t and t+1 and lies opposite corner t+2
        low = np.minimum(faces, np.roll(faces, -1, axis=1))
        high = np.maximum(faces, np.roll(faces, -1, axis=1))
        keys, edge_of = np.unique((low * n + high).ravel(), return_inverse=True)
        edge_of = edge_of.reshape(-1, 3)
        edges = np.stack([keys // n, keys % n], axis=1)
        del low, high, keys
        lengths = np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1)
        counts = np.clip(np.ceil(lengths / spacing).astype(np.int64) - 1, 0, MAX_POINTS_PER_EDGE)
        first = n + np.cumsum(counts) - counts  # node id of each edge's first point
        owner, rank = _ragged_ranges(counts)
        fraction = ((rank + 1) / (counts[owner] + 1))[:, None]
        self.points = np.concatenate([vertices, (1 - fraction) * vertices[edges[owner, 0]]
                                      + fraction * vertices[edges[owner, 1]]])
        del fraction
        steiner_ids = first[owner] + rank
        inner = rank < counts[owner] - 1
        ends = [  # along each edge: vertex, its points in order, vertex
            (edges[:, 0], np.where(counts > 0, first, edges[:, 1])),
            (steiner_ids[inner], steiner_ids[inner] + 1),
            ((first + counts - 1)[counts > 0], edges[counts > 0, 1]),
        ]
        del owner, rank, steiner_ids, inner
        for a, b in ((0, 1), (1, 2), (2, 0)):  # points of two edges of one face
            ea, eb = edge_of[:, a], edge_of[:, b]
            face, pair = _ragged_ranges(counts[ea] * counts[eb])
            per_b = np.maximum(counts[eb[face]], 1)
            ends.append((first[ea[face]] + pair // per_b, first[eb[face]] + pair % per_b))
        for t in range(3):  # a corner and the points of the opposite edge
            opposite = edge_of[:, t]
            face, rank_on = _ragged_ranges(counts[opposite])
            ends.append((faces[face, (t + 2) % 3], first[opposite[face]] + rank_on))
        self.graph = self._symmetric_graph(ends)

    def _symmetric_graph(self, ends: list[tuple[np.ndarray, np.ndarray]]) -> sp.csr_matrix:
        """(N, N) CSR of segment lengths, both directions, from (tail, head) id pairs; 32-bit
        ids where they fit, and lengths computed a block at a time (a 1.3M-face mesh has 43M
        segments)."""
        n = len(self.points)
        index = np.int32 if n < 2 ** 31 - 1 else np.int64
        tail = np.concatenate([e[0] for e in ends]).astype(index)
        head = np.concatenate([e[1] for e in ends]).astype(index)
        ends.clear()
        length = np.empty(len(tail))
        for start in range(0, len(tail), _LENGTH_BLOCK):
            block = slice(start, start + _LENGTH_BLOCK)
            length[block] = np.linalg.norm(self.points[tail[block]] - self.points[head[block]], axis=1)
        np.maximum(length, 1e-300, out=length)
        one_way = sp.csr_matrix((length, (tail, head)), shape=(n, n))
        del tail, head, length
        return (one_way + one_way.T.tocsr()).tocsr()

    @property
    def nbytes(self) -> int:
        g = self.graph
        return int(g.data.nbytes + g.indices.nbytes + g.indptr.nbytes + self.points.nbytes)

    def distances(self, sources: np.ndarray, limit: float = np.inf) -> np.ndarray:
        """(S, V) shortest-path lengths from each source vertex to every vertex (inf beyond
        `limit`); Dijkstra's (S, N) output over all nodes is kept a block of sources at a time."""
        sources = np.asarray(sources, dtype=np.int64)
        block = max(1, _DIJKSTRA_BYTES // (8 * self.graph.shape[0]))
        out = np.empty((len(sources), self.n_vertices))
        for start in range(0, len(sources), block):
            chunk = sources[start:start + block]
            out[start:start + len(chunk)] = dijkstra(self.graph, directed=True, indices=chunk,
                                                     limit=limit)[:, :self.n_vertices]
        return out


def median_edge_length(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Median length of the (F, 3) face edges (interior edges counted twice)."""
    ends = vertices[faces] - vertices[faces[:, [1, 2, 0]]]
    return float(np.median(np.linalg.norm(ends, axis=2)))
