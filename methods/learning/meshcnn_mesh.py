"""MeshCNN's edge mesh (Hanocka et al. 2019, "MeshCNN: A Network with an Edge", section 3): the
edge list, each edge's four one-ring neighbour edges and its five input features. Numpy only.

Conventions (section 3.1, Fig. 3 of the paper):
- Edges are the undirected vertex pairs (min, max), in lexicographic order.
- Each edge e keeps up to two incident faces, its sides. Side 0 is its first face in face
  order; e is read u -> v as that face runs it. With w_0 the apex of side 0 and w_1 that of
  side 1, the neighbours are a = (v, w_0), b = (w_0, u) from side 0 and c = (u, w_1),
  d = (w_1, v) from side 1. On a consistently oriented mesh these are the next and next-next
  edges of each face, the paper's (a, b, c, d); taking side 1 first gives (c, d, a, b), the
  other ordering the paper's symmetric convolution is invariant to. The rule reads the apex
  positions only, so a face whose orientation disagrees with its neighbour's (a non-orientable
  patch) still gets the same four neighbours.
- A boundary edge (one face) has -1 for c and d: MeshConv reads them as zero features, as the
  reference implementation pads them.

[suite choices]
- An edge in more than two faces (non-manifold) keeps the first two faces that reach it in face
  order; each later face on it is dropped from the edge mesh, greedily in face order
  (`EdgeTopology.dropped_faces` counts them), so its other edges become boundary edges.
- Features of a boundary edge: the missing side repeats the present one, so its dihedral angle
  is pi (flat) and its two inner angles and two ratios are equal, as the reference's feature
  code reads a missing side.
- The edge-length ratio is the height of the incident triangle over the edge divided by the
  edge length, the reference code's ratio (the paper's text names the pair without a
  direction); it stays bounded on sliver triangles where the inverse would not.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

N_EDGE_FEATURES = 5  # dihedral angle, two inner angles, two edge-length ratios (section 3.1)
_EPS = 1e-12


class MeshCNNInputError(ValueError):
    """A mesh MeshCNN cannot take; the message names the mesh and the reason."""


@dataclass(frozen=True)
class EdgeTopology:
    """MeshCNN's edge mesh of a set of faces.

    Attributes:
        faces: (F', 3) int64, the faces kept (all of them unless an edge had more than two).
        edges: (E, 2) int64 vertex pairs (min, max), lexicographic.
        gemm: (E, 4) int64 neighbour edges (a, b, c, d) of each edge, -1 where absent (boundary).
        sides: (E, 2) int64 index into `faces` of each edge's two faces, -1 where absent.
        apex: (E, 2) int64 vertex opposite the edge in each side (-1 where absent).
        direction: (E, 2) int64 the edge's endpoints (u, v) as side 0 runs it.
        dropped_faces: faces left out because an edge already had two.
    """

    faces: np.ndarray
    edges: np.ndarray
    gemm: np.ndarray
    sides: np.ndarray
    apex: np.ndarray
    direction: np.ndarray
    dropped_faces: int = 0

    @property
    def n_edges(self) -> int:
        return int(len(self.edges))

    @property
    def boundary(self) -> np.ndarray:
        """(E,) bool: edges with one face."""
        return self.sides[:, 1] < 0


def _half_edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Directed half-edges of faces (F, 3): start and end vertices, both (F, 3), slot k runs
    faces[:, k] -> faces[:, k + 1]."""
    return faces, np.roll(faces, -1, axis=1)


def _edge_keys(faces: np.ndarray) -> np.ndarray:
    """(3 F,) int64 key min << 32 | max of every half-edge's undirected edge, in half-edge order
    (lexicographic in (min, max) when sorted)."""
    start, end = _half_edges(faces)
    return ((np.minimum(start, end) << 32) | np.maximum(start, end)).reshape(-1)


def _manifold_faces(faces: np.ndarray) -> tuple[np.ndarray, int]:
    """The faces kept when every edge may have at most two: greedily in face order. (F, 3) ->
    ((F', 3), number dropped)."""
    _, edge_of = np.unique(_edge_keys(faces), return_inverse=True)
    edge_of = edge_of.reshape(-1, 3)
    if np.bincount(edge_of.ravel()).max(initial=0) <= 2:
        return faces, 0
    used = np.zeros(int(edge_of.max()) + 1, np.int64)
    keep = np.zeros(len(faces), bool)
    for f, ids in enumerate(edge_of):
        if np.all(used[ids] < 2):
            used[ids] += 1
            keep[f] = True
    return faces[keep], int((~keep).sum())


def edge_topology(faces: np.ndarray) -> EdgeTopology:
    """MeshCNN's edge mesh of triangle faces (F, 3) int (section 3.1, the module's conventions)."""
    faces, dropped = _manifold_faces(np.asarray(faces, np.int64).reshape(-1, 3))
    n_faces = len(faces)
    start, end = _half_edges(faces)
    keys, edge_of = np.unique(_edge_keys(faces), return_inverse=True)
    edges = np.stack([keys >> 32, keys & 0xFFFFFFFF], 1).astype(np.int64)
    edge_of = edge_of.reshape(-1).astype(np.int64)
    n_edges = len(edges)
    # half-edge h = 3 f + k; its edge's sides in face order (stable sort by edge)
    order = np.argsort(edge_of, kind="stable")
    first = np.searchsorted(edge_of[order], np.arange(n_edges))
    count = np.bincount(edge_of, minlength=n_edges)
    side_half = np.full((n_edges, 2), -1, np.int64)
    side_half[:, 0] = order[first]
    has_two = count == 2
    side_half[has_two, 1] = order[first[has_two] + 1]
    he_edge = edge_of.reshape(n_faces, 3)
    h0 = side_half[:, 0]
    f0, k0 = h0 // 3, h0 % 3
    u, v = start[f0, k0], end[f0, k0]
    w0 = faces[f0, (k0 + 2) % 3]
    gemm = np.full((n_edges, 4), -1, np.int64)
    gemm[:, 0] = he_edge[f0, (k0 + 1) % 3]  # a = (v, w0)
    gemm[:, 1] = he_edge[f0, (k0 + 2) % 3]  # b = (w0, u)
    apex = np.full((n_edges, 2), -1, np.int64)
    apex[:, 0] = w0
    sides = np.full((n_edges, 2), -1, np.int64)
    sides[:, 0] = f0
    h1 = side_half[has_two, 1]
    f1, k1 = h1 // 3, h1 % 3
    consistent = start[f1, k1] == v[has_two]  # side 1 runs the edge v -> u
    nxt, nxt2 = he_edge[f1, (k1 + 1) % 3], he_edge[f1, (k1 + 2) % 3]
    gemm[has_two, 2] = np.where(consistent, nxt, nxt2)  # c = (u, w1)
    gemm[has_two, 3] = np.where(consistent, nxt2, nxt)  # d = (w1, v)
    apex[has_two, 1] = faces[f1, (k1 + 2) % 3]
    sides[has_two, 1] = f1
    return EdgeTopology(faces=faces, edges=edges, gemm=gemm, sides=sides, apex=apex,
                        direction=np.stack([u, v], 1), dropped_faces=dropped)


def _unit(vectors: np.ndarray) -> np.ndarray:
    return vectors / np.maximum(np.linalg.norm(vectors, axis=-1, keepdims=True), _EPS)


def edge_features(vertices: np.ndarray, topology: EdgeTopology) -> np.ndarray:
    """The five input features of every edge (section 3.1): (E, 5) float64 columns
    [dihedral angle, smaller inner angle, larger inner angle, smaller ratio, larger ratio].

    - dihedral angle: pi - arccos(n_0 . n_1), n_s the unit normal of side s oriented as if the
      mesh were consistently oriented (side 0 as (u, v, w_0), side 1 as (v, u, w_1)); pi on a
      flat pair;
    - inner angle of side s: the angle at w_s between w_s -> u and w_s -> v;
    - ratio of side s: the height of w_s over the edge divided by the edge length, |(v - u) x
      (w_s - u)| / |v - u|^2.
    Each per-side pair is sorted, so that swapping the sides (the two orderings of section 3.2)
    leaves the features as they are. All five are invariant to rigid motion and uniform scaling.
    """
    x = np.asarray(vertices, np.float64)
    u, v = x[topology.direction[:, 0]], x[topology.direction[:, 1]]
    boundary = topology.boundary
    apex1 = np.where(boundary, topology.apex[:, 0], topology.apex[:, 1])
    w0, w1 = x[topology.apex[:, 0]], x[apex1]
    base = v - u
    length_sq = np.maximum(np.einsum("ij,ij->i", base, base), _EPS)
    cross0 = np.cross(base, w0 - u)
    cross1 = np.cross(u - v, w1 - v)
    normals0, normals1 = _unit(cross0), np.where(boundary[:, None], _unit(cross0), _unit(cross1))
    dihedral = np.pi - np.arccos(np.clip(np.einsum("ij,ij->i", normals0, normals1), -1.0, 1.0))

    def inner_angle(w: np.ndarray) -> np.ndarray:
        cosine = np.einsum("ij,ij->i", _unit(u - w), _unit(v - w))
        return np.arccos(np.clip(cosine, -1.0, 1.0))

    angles = np.stack([inner_angle(w0), inner_angle(w1)], 1)
    ratios = np.stack([np.linalg.norm(cross0, axis=1), np.linalg.norm(cross1, axis=1)], 1) / length_sq[:, None]
    ratios[boundary, 1] = ratios[boundary, 0]
    return np.column_stack([dihedral, np.sort(angles, axis=1), np.sort(ratios, axis=1)])

