"""MeshCNN's task-driven mesh pooling as edge collapses (Hanocka et al. 2019, section 3.3, Fig. 4).
Numpy and plain Python: the collapses of one mesh at one level, the network gathers the features.

The edges are visited once each in increasing order of `priority` (the squared L2 norm of
their features at that layer, the reference's queue; ties by edge index), and an edge is
collapsed when that keeps the surface a 2-manifold, until the mesh has at most `target` edges
(or no edge is left to try). Collapsing e = (u, v) with faces (u, v, w_0) and (v, u, w_1)
merges v into u, removes the two faces and e, and merges (v, w_0) into (u, w_0) and (v, w_1)
into (u, w_1): three edges fewer, the Euler characteristic unchanged.

An edge is skipped (section 3.3: a collapse must leave the mesh manifold) when
- it, or an edge at either endpoint, lies on the boundary (one face): the reference leaves
  boundaries alone too;
- the one-rings of u and v share any vertex other than w_0 and w_1 (the link condition, the
  reference's one-ring check: a collapse would glue two sheets together);
- w_0 or w_1 has valence 3 (after the collapse it would be left with two faces on the same
  three vertices; the reference removes such triplets instead, here they are kept).

Features of the pooled edge are the mean over the group of input edges merged into it (the
reference's `rebuild_features`); e itself joins both groups (u, w_0) and (u, w_1), again as
there. Unpooling gives each input edge the mean of the pooled edges whose group holds it, so an
edge that was never merged gets its own pooled feature back.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from methods.learning.meshcnn_mesh import EdgeTopology, edge_topology


@dataclass(frozen=True)
class PoolResult:
    """One pooling step of one mesh.

    Attributes:
        topology: the pooled edge mesh (E' edges).
        group_rows, group_cols: (M,) int64 membership pairs: pooled edge group_rows[m] holds
            input edge group_cols[m]; every input edge is in at least one group.
    """

    topology: EdgeTopology
    group_rows: np.ndarray
    group_cols: np.ndarray


class _Collapser:
    """Mutable adjacency of one edge mesh while its edges are collapsed; `rank` (E,) is each
    edge's position in the visiting order."""

    def __init__(self, topology: EdgeTopology, rank: np.ndarray) -> None:
        faces = topology.faces
        self.rank = rank.tolist()
        edge_list = [tuple(pair) for pair in topology.edges.tolist()]
        self.faces = faces.tolist()
        self.face_alive = [True] * len(faces)
        self.ends = dict(enumerate(edge_list))
        self.key = {pair: e for e, pair in enumerate(edge_list)}
        self.edge_faces = [[f for f in pair if f >= 0] for pair in topology.sides.tolist()]
        n_vertices = int(max(faces.max(initial=-1), topology.edges.max(initial=-1))) + 1
        self.vertex_edges = _incidence(topology.edges, n_vertices)
        self.vertex_faces = _incidence(faces, n_vertices)
        on_boundary = np.zeros(n_vertices, bool)
        on_boundary[topology.edges[topology.boundary].ravel()] = True
        self.on_boundary = on_boundary.tolist()
        self.members: dict[int, set[int]] = {}  # groups of more than the edge itself
        self.n_edges = len(edge_list)

    def _group(self, e: int) -> set[int]:
        return self.members.get(e) or {e}

    def _other(self, e: int, x: int) -> int:
        a, b = self.ends[e]
        return b if a == x else a

    def _ring(self, x: int) -> set[int]:
        return {self._other(e, x) for e in self.vertex_edges[x]}

    def _apex(self, f: int, u: int, v: int) -> int:
        return next(x for x in self.faces[f] if x != u and x != v)

    def can_collapse(self, e: int) -> bool:
        """Whether collapsing live edge `e` keeps the surface a closed 2-manifold locally."""
        if e not in self.ends or len(self.edge_faces[e]) != 2:
            return False
        u, v = self.ends[e]
        if self.on_boundary[u] or self.on_boundary[v]:
            return False
        w0, w1 = (self._apex(f, u, v) for f in self.edge_faces[e])
        if w0 == w1 or len(self.vertex_edges[w0]) <= 3 or len(self.vertex_edges[w1]) <= 3:
            return False
        return self._ring(u) & self._ring(v) == {w0, w1}

    def _remove_edge(self, e: int) -> None:
        a, b = self.ends.pop(e)
        del self.key[(min(a, b), max(a, b))]
        self.vertex_edges[a].discard(e)
        self.vertex_edges[b].discard(e)
        self.n_edges -= 1

    def _merge_side(self, e: int, f: int, u: int, v: int) -> None:
        """Merge (v, w) and (u, w) across face f of e = (u, v) into one edge, which keeps the id of
        the two that comes later in the visiting order (`rank`), so that which one is visited
        does not hang on the vertex labels."""
        w = self._apex(f, u, v)
        kept, gone = self.key[(min(u, w), max(u, w))], self.key[(min(v, w), max(v, w))]
        if self.rank[gone] > self.rank[kept]:
            kept, gone = gone, kept
        self.members[kept] = self._group(kept) | self._group(gone) | self._group(e)
        self.members.pop(gone, None)
        self.edge_faces[kept] = [g for g in self.edge_faces[kept] if g != f] + \
                                [g for g in self.edge_faces[gone] if g != f]
        self._remove_edge(gone)

    def collapse(self, e: int) -> None:
        """Collapse `e` (checked by `can_collapse`): v merged into u."""
        u, v = self.ends[e]
        f0, f1 = self.edge_faces[e]
        self._merge_side(e, f0, u, v)
        self._merge_side(e, f1, u, v)
        self.members.pop(e, None)
        self._remove_edge(e)
        for f in (f0, f1):
            self.face_alive[f] = False
            for x in self.faces[f]:
                self.vertex_faces[x].discard(f)
        for moved in list(self.vertex_edges[v]):
            y = self._other(moved, v)
            del self.key[(min(v, y), max(v, y))]
            self.ends[moved] = (min(u, y), max(u, y))
            self.key[self.ends[moved]] = moved
            self.vertex_edges[u].add(moved)
        self.vertex_edges[v] = set()
        for f in self.vertex_faces[v]:
            self.faces[f] = [u if x == v else x for x in self.faces[f]]
            self.vertex_faces[u].add(f)
        self.vertex_faces[v] = set()

    def result(self) -> PoolResult:
        faces = np.array([f for f, alive in zip(self.faces, self.face_alive, strict=True) if alive],
                         np.int64).reshape(-1, 3)
        pooled = edge_topology(faces)
        live = list(self.ends)
        ends = np.array([self.ends[e] for e in live], np.int64).reshape(-1, 2)
        pooled_keys = (pooled.edges[:, 0] << 32) | pooled.edges[:, 1]
        new_ids = np.searchsorted(pooled_keys, (ends[:, 0] << 32) | ends[:, 1])
        sizes, cols = [], []
        for e in live:
            group = self.members.get(e)
            if group is None:
                sizes.append(1)
                cols.append(e)
            else:
                sizes.append(len(group))
                cols.extend(sorted(group))
        rows = np.repeat(new_ids, sizes).astype(np.int64)
        return PoolResult(pooled, rows, np.asarray(cols, np.int64))


def _incidence(cells: np.ndarray, n_vertices: int) -> list[set[int]]:
    """For every vertex, the set of rows of `cells` (C, k) that hold it."""
    flat = cells.reshape(-1)
    order = np.argsort(flat, kind="stable")
    owner = (order // cells.shape[1]).tolist()
    bounds = np.searchsorted(flat[order], np.arange(n_vertices + 1)).tolist()
    return [set(owner[bounds[x]:bounds[x + 1]]) for x in range(n_vertices)]


def pool_edges(topology: EdgeTopology, priority: np.ndarray, target: int) -> PoolResult:
    """Collapse edges of `topology` in increasing `priority` (E,) order until at most `target`
    edges remain or every edge was tried once (the module docstring). Returns the pooled edge
    mesh and the membership of each input edge in the pooled edges' groups."""
    order = np.lexsort((np.arange(len(priority)), np.asarray(priority, np.float64)))
    rank = np.empty(len(order), np.int64)
    rank[order] = np.arange(len(order))
    state = _Collapser(topology, rank)
    if state.n_edges > target:
        for e in order.tolist():
            if state.can_collapse(e):
                state.collapse(e)
                if state.n_edges <= target:
                    break
    return state.result()
