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
        self.n_vertices = len(vertices)
        # face edge t joins corners t and t+1 and lies opposite corner t+2
        face_edges = np.sort(np.stack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], axis=1), axis=2)
        edges, edge_of = np.unique(face_edges.reshape(-1, 2), axis=0, return_inverse=True)
        edge_of = edge_of.reshape(-1, 3)
        lengths = np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1)
        counts = np.clip(np.ceil(lengths / spacing).astype(np.int64) - 1, 0, MAX_POINTS_PER_EDGE)
        first = self.n_vertices + np.cumsum(counts) - counts  # node id of each edge's first point
        owner, rank = _ragged_ranges(counts)
        fraction = ((rank + 1) / (counts[owner] + 1))[:, None]
        self.points = np.concatenate([vertices, (1 - fraction) * vertices[edges[owner, 0]]
                                      + fraction * vertices[edges[owner, 1]]])
        steiner_ids = first[owner] + rank
        ends = [  # along each edge: vertex, its points in order, vertex
            (edges[:, 0], np.where(counts > 0, first, edges[:, 1])),
            (steiner_ids[rank < counts[owner] - 1], steiner_ids[rank < counts[owner] - 1] + 1),
            ((first + counts - 1)[counts > 0], edges[counts > 0, 1]),
        ]
        for a, b in ((0, 1), (1, 2), (2, 0)):  # points of two edges of one face
            ea, eb = edge_of[:, a], edge_of[:, b]
            face, pair = _ragged_ranges(counts[ea] * counts[eb])
            per_b = np.maximum(counts[eb[face]], 1)
            ends.append((first[ea[face]] + pair // per_b, first[eb[face]] + pair % per_b))
        for t in range(3):  # a corner and the points of the opposite edge
            opposite = edge_of[:, t]
            face, rank_on = _ragged_ranges(counts[opposite])
            ends.append((faces[face, (t + 2) % 3], first[opposite[face]] + rank_on))
        tail = np.concatenate([e[0] for e in ends])
        head = np.concatenate([e[1] for e in ends])
        length = np.maximum(np.linalg.norm(self.points[tail] - self.points[head], axis=1), 1e-300)
        n = len(self.points)
        self.graph = sp.csr_matrix((np.concatenate([length, length]),
                                    (np.concatenate([tail, head]), np.concatenate([head, tail]))), shape=(n, n))

    @property
    def nbytes(self) -> int:
        g = self.graph
        return int(g.data.nbytes + g.indices.nbytes + g.indptr.nbytes + self.points.nbytes)

    def distances(self, sources: np.ndarray, limit: float = np.inf) -> np.ndarray:
        """(S, V) shortest-path lengths from each source vertex to every vertex (inf beyond `limit`)."""
        sources = np.asarray(sources, dtype=np.int64)
        return dijkstra(self.graph, directed=True, indices=sources, limit=limit)[:, :self.n_vertices]


def median_edge_length(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Median length of the (F, 3) face edges (interior edges counted twice)."""
    ends = vertices[faces] - vertices[faces[:, [1, 2, 0]]]
    return float(np.median(np.linalg.norm(ends, axis=2)))
