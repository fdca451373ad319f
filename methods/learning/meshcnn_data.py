"""MeshCNN's data: the mesh simplified to the edge budget, its edge mesh, features and targets, and
the batches of several meshes (Hanocka et al. 2019, section 3; docs/protocol.md section 7).

[suite choices, fields of `LearnConfig`]
- A mesh with more than `meshcnn_edges` edges (2,250, about the 2,280 input edges of MeshCNN's
  COSEG segmentation) is simplified by the suite's decimation (`geometry.decimation.simplify`,
  QSlim in the principal frame, so a rigid motion or scaling moves the result along) to about
  that many edges: the vertex target is the budget times the mesh's V / E. QSlim keeps an
  edge-manifold input manifold; a result that still has non-manifold edges loses the extra faces
  (`meshcnn_mesh`). A mesh within the budget is taken as it is.
- The network predicts per edge; the edges' mean at each simplified vertex is its value, and
  every vertex of the full mesh takes the barycentric interpolation of those values at its
  closest point on the simplified surface (`geometry.decimation.barycentric_transfer`): `up_idx`
  and `up_w` (V, 3), the format `network.saliency_from_output` reads for every network.
- Targets live on the simplified vertices: the heat map interpolated at their positions on the
  full mesh (region loss); for the BCE target, a simplified vertex is positive when its nearest
  full-mesh vertex is, or when any full-mesh vertex whose nearest simplified vertex it is, is
  (the rule of the other networks' subsets).
- Augmentation moves the simplified vertices (the trainer's rotation, scale and jitter, on the
  positions normalised as the other networks' are) and the five features are recomputed from the
  moved vertices on the host: rotation and scaling leave them unchanged, jitter does not.
- A mesh with no face, or whose edge mesh is empty, is refused with `MeshCNNInputError`.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp
import torch

from geometry.decimation import barycentric_transfer, nearest_vertex_map, simplify
from geometry.mesh import Mesh
from methods.learning import features as feats
from methods.learning.meshcnn_mesh import MeshCNNInputError, edge_features, edge_topology

BUDGET_RETRIES = 2  # simplifications tried when a result lands above TARGET_SLACK x the edge budget
TARGET_SLACK = 1.1


def _three_per_row(transfer: sp.csr_matrix) -> tuple[np.ndarray, np.ndarray]:
    """(N, V_s) transfer with up to three entries per row -> (N, 3) indices and weights (zero-padded)."""
    coo = transfer.tocoo()
    order = np.lexsort((coo.col, coo.row))
    rows, cols, data = coo.row[order], coo.col[order], coo.data[order]
    slot = np.arange(len(rows)) - np.searchsorted(rows, rows)
    index = np.zeros((transfer.shape[0], 3), np.int64)
    weight = np.zeros((transfer.shape[0], 3), np.float32)
    index[rows, slot] = cols
    weight[rows, slot] = data
    empty = weight.sum(1) == 0
    index[empty] = index[empty, :1]  # a row that kept no entry (cannot happen on a mesh with faces)
    return index, weight


def simplify_to_edge_budget(mesh: Mesh, max_edges: int) -> Mesh:
    """`mesh` itself when it has at most `max_edges` edges, else its QSlim simplification to
    about that many (retried with a smaller vertex target when it lands above the slack)."""
    n_edges = len(mesh.edges)
    if n_edges <= max_edges:
        return mesh
    target = max(4, int(round(max_edges * mesh.n_vertices / n_edges)))
    simplified = simplify(mesh, target)
    for _ in range(BUDGET_RETRIES):
        if len(simplified.edges) <= TARGET_SLACK * max_edges or target <= 4:
            break
        target = max(4, int(target * max_edges / len(simplified.edges)))
        simplified = simplify(mesh, target)
    return simplified


def carried_back(mesh: Mesh, simplified: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) indices into the simplified vertices and (V, 3) weights carrying a simplified
    per-vertex field to every vertex of `mesh` (identity when nothing was simplified)."""
    if simplified is mesh:
        index = np.repeat(np.arange(mesh.n_vertices)[:, None], 3, axis=1)
        weight = np.tile(np.array([1.0, 0.0, 0.0], np.float32), (mesh.n_vertices, 1))
        return index, weight
    return _three_per_row(barycentric_transfer(mesh.vertices, simplified))


def simplified_target(mesh: Mesh, simplified: Mesh, target_vertex: np.ndarray, binary: bool) -> np.ndarray:
    """(V_s,) target on the simplified vertices from the (V,) target of the full mesh."""
    full = np.asarray(target_vertex, np.float64)
    if simplified is mesh:
        return full
    if binary:
        nearest_full = nearest_vertex_map(simplified.vertices, mesh)
        pooled = np.zeros(simplified.n_vertices)
        np.maximum.at(pooled, nearest_vertex_map(mesh.vertices, simplified), full)
        return np.maximum(pooled, full[nearest_full])
    return np.asarray(barycentric_transfer(simplified.vertices, mesh) @ full)


def prepare_meshcnn(cfg, mesh: Mesh, *, target_vertex: np.ndarray | None = None,
                    region_threshold: float | None = None) -> dict:
    """The prepared item of one mesh (the keys of `data.prepare`, MeshCNN's own inside).

    Returns a dict: topology (the simplified mesh's `EdgeTopology`, E edges), vertices (V_s, 3)
    float64 normalised simplified vertices, pos (V_s, 3) float32 the same, extra (E, 5) float32
    unaugmented edge features, vector_col None, plan [] (no point plan), up_idx / up_w (V, 3),
    target (V_s,) float32 and in_region (V_s,) bool when asked for. Raises `MeshCNNInputError`
    naming the mesh when it has no face or no edge.
    """
    if mesh.n_faces == 0:
        raise MeshCNNInputError(f"meshcnn: mesh {mesh.name!r} has no faces, so no edge mesh")
    simplified = simplify_to_edge_budget(mesh, cfg.meshcnn_edges)
    topology = edge_topology(simplified.faces)
    if topology.n_edges == 0:
        raise MeshCNNInputError(f"meshcnn: mesh {mesh.name!r} has no edges left after simplification")
    vertices = feats.normalise_points(simplified, simplified.vertices)
    up_idx, up_w = carried_back(mesh, simplified)
    out = {"topology": topology, "vertices": vertices, "pos": vertices.astype(np.float32),
           "extra": edge_features(vertices, topology).astype(np.float32), "vector_col": None, "plan": [],
           "up_idx": up_idx, "up_w": up_w, "dropped_faces": topology.dropped_faces}
    if target_vertex is not None:
        target = simplified_target(mesh, simplified, target_vertex, binary=cfg.loss == "bce")
        out["target"] = target.astype(np.float32)
        if region_threshold is not None:
            out["in_region"] = target > region_threshold
    return out


def _moved_features(cfg, item: dict, augmentation) -> np.ndarray:
    """(E, 5) features of the item's simplified mesh with its vertices rotated, scaled and jittered."""
    rotation, scale, jitter = augmentation
    vertices = item["vertices"] @ np.asarray(rotation).T * float(scale)
    if cfg.aug_jitter > 0:
        vertices = vertices + jitter
    return edge_features(vertices, item["topology"])


def meshcnn_batch(cfg, items: Sequence[dict], device: torch.device, augmentations: Sequence) -> dict:
    """Collate prepared MeshCNN items: x (sum E, 5) float32 edge features on `device` (recomputed
    from the augmented vertices where an augmentation is given), topologies (one `EdgeTopology`
    per mesh, on the host), n_vertices per mesh, offsets [[cumulative V_s]] (the loss's per-mesh
    split), and target / in_region (sum V_s,) when every item has them."""
    parts = []
    for it, aug in zip(items, augmentations, strict=True):
        if aug is not None:
            parts.append(torch.from_numpy(_moved_features(cfg, it, aug).astype(np.float32)))
        else:
            extra = it["extra"]
            parts.append(extra if torch.is_tensor(extra) else torch.from_numpy(np.asarray(extra, np.float32)))
    n_vertices = [int(it["pos"].shape[0]) for it in items]
    batch: dict = {"x": torch.cat([p.to(device) for p in parts]), "topologies": [it["topology"] for it in items],
                   "n_vertices": n_vertices, "offsets": [list(np.cumsum(n_vertices).astype(int))]}
    for key in ("target", "in_region"):
        if all(key in it for it in items):
            values = [it[key] if torch.is_tensor(it[key]) else torch.from_numpy(np.asarray(it[key])) for it in items]
            batch[key] = torch.cat([v.to(device) for v in values])
    return batch
