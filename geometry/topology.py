"""Connectivity of triangle meshes: face adjacency, one-ring faces, the 9-face patch."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def face_adjacency(faces: np.ndarray) -> np.ndarray:
    """Edge-adjacent face across each edge of each face.

    Edge e of face f joins faces[f, e] and faces[f, (e + 1) % 3]. On a non-manifold edge
    (more than two faces) the face with the smallest other index is taken.

    Args:
        faces: (F, 3) int64.
    Returns:
        (F, 3) int64, -1 where the edge is on a boundary.
    """
    n_faces = len(faces)
    starts = faces.reshape(-1)
    ends = faces[:, [1, 2, 0]].reshape(-1)
    keys = np.sort(np.stack([starts, ends], axis=1), axis=1)
    owner = np.repeat(np.arange(n_faces), 3)
    order = np.lexsort((owner, keys[:, 1], keys[:, 0]))
    sorted_keys = keys[order]
    same_as_next = np.all(sorted_keys[1:] == sorted_keys[:-1], axis=1)
    adjacency = np.full(3 * n_faces, -1, dtype=np.int64)
    first = order[:-1][same_as_next]
    second = order[1:][same_as_next]
    # Fill from the back so that, on a non-manifold run, the earliest partner wins.
    adjacency[second[::-1]] = owner[first[::-1]]
    unset = adjacency[first] == -1
    adjacency[first[unset]] = owner[second[unset]]
    return adjacency.reshape(n_faces, 3)


def vertex_face_incidence(faces: np.ndarray, n_vertices: int) -> sp.csr_matrix:
    """(V, F) CSR matrix with A[v, f] = 1 when face f touches vertex v (the one-ring faces)."""
    n_faces = len(faces)
    rows = faces.reshape(-1)
    cols = np.repeat(np.arange(n_faces), 3)
    data = np.ones(rows.shape[0], dtype=np.float64)
    incidence = sp.csr_matrix((data, (rows, cols)), shape=(n_vertices, n_faces))
    incidence.data[:] = 1.0
    return incidence


def face_to_vertex_mean(incidence: sp.csr_matrix, face_values: np.ndarray) -> np.ndarray:
    """Mean of per-face values over each vertex's one-ring faces (docs/protocol.md section 3, step 1).

    Args:
        incidence: (V, F) from `vertex_face_incidence`.
        face_values: (F,) or (F, C).
    Returns:
        (V,) or (V, C); a vertex with no faces gets 0.
    """
    counts = np.asarray(incidence.sum(axis=1)).reshape(-1)
    sums = incidence @ face_values
    counts = np.maximum(counts, 1.0)
    return sums / (counts if sums.ndim == 1 else counts[:, None])


def nine_face_patch(adjacency: np.ndarray) -> np.ndarray:
    """The 9-face patch of every face (SchellingFormer, Figure 3; docs/protocol.md section 6).

    The patch is the 3 edge-adjacent faces (1-ring) and, for each of them, its 2 other
    edge-adjacent faces (2-ring): 3 + 6 = 9 faces, the centre face itself excluded.

    Args:
        adjacency: (F, 3) from `face_adjacency`, -1 on boundaries.
    Returns:
        (F, 9) int64 face indices, -1 where the patch is cut by a boundary, or where a
        face would appear twice (tiny or irregular meshes); entries are unique per row.
    """
    n_faces = len(adjacency)
    centre = np.arange(n_faces)
    ring1 = adjacency
    padded = np.vstack([adjacency, np.full((1, 3), -1, dtype=np.int64)])
    ring2_all = padded[ring1]  # (F, 3, 3), -1 rows for missing ring-1 faces
    ring2 = np.full((n_faces, 3, 2), -1, dtype=np.int64)
    for slot in range(3):
        cand = ring2_all[:, slot, :]  # (F, 3)
        keep = cand != centre[:, None]
        # Each ring-1 face has the centre once among its neighbours; keep the other two in order.
        order = np.argsort(~keep, axis=1, kind="stable")
        ring2[:, slot, :] = np.take_along_axis(np.where(keep, cand, -1), order, axis=1)[:, :2]
    patch = np.concatenate([ring1, ring2.reshape(n_faces, 6)], axis=1)
    patch = np.where(patch == centre[:, None], -1, patch)
    sorted_patch = np.sort(patch, axis=1)
    duplicate = np.zeros_like(patch, dtype=bool)
    dup_sorted = np.zeros_like(sorted_patch, dtype=bool)
    dup_sorted[:, 1:] = (sorted_patch[:, 1:] == sorted_patch[:, :-1]) & (sorted_patch[:, 1:] >= 0)
    if dup_sorted.any():
        for row in np.nonzero(dup_sorted.any(axis=1))[0]:
            seen: set[int] = set()
            for j, f in enumerate(patch[row]):
                if f >= 0 and f in seen:
                    duplicate[row, j] = True
                seen.add(int(f))
    patch[duplicate] = -1
    return patch


def connected_components(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """(V,) int64 component label of each vertex (connectivity through faces)."""
    from scipy.sparse.csgraph import connected_components as cc

    starts = faces.reshape(-1)
    ends = faces[:, [1, 2, 0]].reshape(-1)
    graph = sp.coo_matrix((np.ones(len(starts)), (starts, ends)), shape=(n_vertices, n_vertices))
    _, labels = cc(graph, directed=False)
    return labels.astype(np.int64)


def euler_characteristic(faces: np.ndarray, n_vertices: int) -> int:
    """V - E + F over the referenced vertices."""
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    n_edges = len(np.unique(edges, axis=0))
    n_used = len(np.unique(faces))
    return int(n_used - n_edges + len(faces))
