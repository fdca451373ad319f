"""Point operations without dense N x N tensors (docs/protocol.md sections 7 and 9).

- kNN: scipy cKDTree on CPU numpy (about 10x faster than cdist+topk at 10k points), returned
  as torch indices; `knn_chunked` is the torch fallback, computing distances one block of
  queries at a time, never all N x N at once. `knn_exhaustive` is the exact kNN in feature
  space (DGCNN's dynamic graph): faiss's flat L2 index for float32 CPU tensors (3.2x faster
  than `knn_chunked` at 16,384 points x 64 channels, same neighbour sets), `knn_chunked` for
  anything else.
- Farthest point sampling: a torch loop from a seeded start index.
- 3-NN inverse-distance interpolation (1/d for Point Transformer, 1/d^2 for PointNet++) and
  gather helpers.
- `build_level_plan`: every index a U-Net needs for one sample (FPS samples per level, the
  transition-down grouping, the per-level self neighbourhood with its Laplacian weights L~, the
  3-NN interpolation back up). It is computed ONCE per sample outside autograd and reused by
  every layer of a level (and by every epoch: the trainer caches it per training sample).
"""
from __future__ import annotations

from collections.abc import Sequence
from types import ModuleType

import numpy as np
import torch
from scipy.spatial import cKDTree

from geometry.affinity import AffinityParams, knn_gaussian_affinity

faiss: ModuleType | None
try:
    import faiss
except ImportError:  # faiss-cpu comes with the `learned` extra; without it only speed changes
    faiss = None

MIN_LEVEL_POINTS = 4


def _pad_columns(array: np.ndarray, k: int) -> np.ndarray:
    """Repeat the last column until `array` has k columns (a point set smaller than k).

    Only for consumers that are indifferent to repeats (max-pooling); anything that sums or
    normalises over neighbours takes the `neighbour_mask` of the level as well.
    """
    if array.shape[1] >= k:
        return array[:, :k]
    reps = np.repeat(array[:, -1:], k - array.shape[1], axis=1)
    return np.concatenate([array, reps], axis=1)


def neighbour_mask(n_rows: int, n_real: int, k: int) -> np.ndarray:
    """(n_rows, k) bool: True for the first min(n_real, k) columns, the real neighbours."""
    return np.broadcast_to(np.arange(k) < min(n_real, k), (n_rows, k)).copy()


def knn_numpy(points: np.ndarray, k: int, queries: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """k nearest neighbours of `queries` (default: the points themselves) among `points`.

    Uses a KD-tree. When the set has fewer than k points the last neighbour is repeated,
    so the result always has k columns (what batching of several meshes needs).

    Returns:
        distances (M, k) float64 ascending, indices (M, k) int64.
    """
    points = np.asarray(points, np.float64)
    queries = points if queries is None else np.asarray(queries, np.float64)
    kk = int(min(k, len(points)))
    # one worker: thread start-up costs more than it saves on the sizes used here
    dist, idx = cKDTree(points).query(queries, k=kk, workers=1 if len(queries) < 50_000 else -1)
    if kk == 1:
        dist, idx = dist[:, None], idx[:, None]
    return _pad_columns(np.asarray(dist, np.float64), k), _pad_columns(np.asarray(idx, np.int64), k)


def knn(points, k: int, queries=None) -> torch.Tensor:
    """KD-tree kNN on CPU; accepts numpy arrays or tensors; returns (M, k) int64 torch indices."""
    p = points.detach().cpu().numpy() if torch.is_tensor(points) else np.asarray(points)
    q = None if queries is None else (queries.detach().cpu().numpy() if torch.is_tensor(queries)
                                      else np.asarray(queries))
    return torch.from_numpy(knn_numpy(p, k, q)[1])


@torch.no_grad()
def knn_chunked(points: torch.Tensor, k: int, queries: torch.Tensor | None = None,
                chunk: int = 1024) -> torch.Tensor:
    """Torch kNN (any dimension, any device) over blocks of `chunk` queries.

    Peak memory is chunk x N distances, never N x N. Ties are broken by topk (smallest index
    first on CPU in practice); the query itself is included when queries is None.

    Returns:
        (M, k) int64 indices, ascending distance; padded like `knn_numpy` when N < k.
    """
    queries = points if queries is None else queries
    kk = int(min(k, points.shape[0]))
    sq = (points * points).sum(1)
    out = []
    for start in range(0, queries.shape[0], chunk):
        q = queries[start:start + chunk]
        d = (q * q).sum(1, keepdim=True) - 2.0 * q @ points.T + sq[None, :]
        out.append(torch.topk(d, kk, dim=1, largest=False, sorted=True).indices)
    idx = torch.cat(out, 0) if out else torch.zeros((0, kk), dtype=torch.long, device=points.device)
    if kk < k:
        idx = torch.cat([idx, idx[:, -1:].expand(-1, k - kk)], 1)
    return idx


@torch.no_grad()
def knn_exhaustive(points: torch.Tensor, k: int) -> torch.Tensor:
    """Exact kNN of every point among `points` (N, C), the query itself included.

    Float32 CPU tensors go to faiss's `IndexFlatL2` (blocked BLAS distances and per-query
    heaps; it computes |q|^2 + |p|^2 - 2 q.p like `knn_chunked`, on as many threads as torch
    is allowed); other dtypes and devices go to `knn_chunked`. Ties may be ordered differently.

    Returns:
        (N, k) int64 indices, ascending distance; padded like `knn_numpy` when N < k.
    """
    if faiss is None or points.device.type != "cpu" or points.dtype != torch.float32:
        return knn_chunked(points, k)
    kk = int(min(k, points.shape[0]))
    array = np.ascontiguousarray(points.numpy())
    faiss.omp_set_num_threads(torch.get_num_threads())
    index = faiss.IndexFlatL2(array.shape[1])
    index.add(array)
    _, idx = index.search(array, kk)
    return torch.from_numpy(_pad_columns(idx.astype(np.int64), k))


@torch.no_grad()
def farthest_point_sample(points, m: int, start: int = 0) -> torch.Tensor:
    """Farthest point sampling: m indices into points, the first one `start`.

    A plain loop (docs/protocol.md section 7), in float64: over numpy coordinate columns on the CPU
    (about 2x faster than the same torch loop, whose (N, 3) row sums are slow), over torch
    tensors for a tensor on an accelerator. Ties go to the smallest index (argmax), so the
    result is deterministic given `start`.

    Returns:
        (m,) int64 torch tensor (m clipped to N).
    """
    on_device = torch.is_tensor(points) and points.device.type != "cpu"
    if on_device:
        p = points.detach().double()
        n = p.shape[0]
        m = int(min(m, n))
        out = torch.empty(m, dtype=torch.long, device=p.device)
        dist = torch.full((n,), float("inf"), dtype=torch.float64, device=p.device)
        far = torch.tensor(int(start) % max(n, 1), device=p.device)
        for i in range(m):
            out[i] = far
            torch.minimum(dist, ((p - p[far]) ** 2).sum(1), out=dist)
            far = torch.argmax(dist)
        return out
    p = points.detach().cpu().numpy() if torch.is_tensor(points) else np.asarray(points)
    x, y, z = (np.ascontiguousarray(c, dtype=np.float64) for c in p.T)
    n = len(x)
    m = int(min(m, n))
    chosen = np.empty(m, dtype=np.int64)
    min_d2 = np.full(n, np.inf)
    far_idx = int(start) % max(n, 1)
    for i in range(m):
        chosen[i] = far_idx
        d = (x - x[far_idx]) ** 2
        d += (y - y[far_idx]) ** 2
        d += (z - z[far_idx]) ** 2
        np.minimum(min_d2, d, out=min_d2)
        far_idx = int(min_d2.argmax())
    return torch.from_numpy(chosen)


def three_nn_weights(source: np.ndarray, target: np.ndarray, eps: float = 1e-8, power: float = 1.0
                     ) -> tuple[np.ndarray, np.ndarray]:
    """3-NN inverse-distance interpolation from `source` points to `target` points.

    Weights are 1/d^power normalised to sum 1: power 1 as in Point Transformer's
    interpolation (SchellingFormer), power 2 as in PointNet++'s feature propagation, whose
    three_nn returns squared distances. With fewer than 3 source points the missing
    neighbours get weight 0.

    Returns:
        idx (M, 3) int64 into source, weights (M, 3) float32 summing to 1.
    """
    dist, idx = knn_numpy(source, 3, target)
    w = 1.0 / (dist ** power + eps)
    w[:, min(3, len(source)):] = 0.0
    w = w / w.sum(1, keepdims=True)
    return idx, w.astype(np.float32)


def gather(x: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """x (N, C), idx (...) int64 -> (..., C) via index_select (no advanced-indexing copies)."""
    return x.index_select(0, idx.reshape(-1)).reshape(*idx.shape, x.shape[-1])


def interpolate(x: torch.Tensor, idx: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """3-NN interpolation: x (N_src, C), idx/weight (M, 3) -> (M, C)."""
    return (gather(x, idx) * weight.unsqueeze(-1)).sum(1)


def segment_max(x: torch.Tensor, offsets: Sequence[int]) -> torch.Tensor:
    """Per-sample max over rows: x (N, C), offsets = cumulative sizes -> (B, C)."""
    starts = [0, *offsets[:-1]]
    return torch.stack([x[s:e].max(0).values for s, e in zip(starts, offsets, strict=True)])


def segment_mean(x: torch.Tensor, offsets: Sequence[int]) -> torch.Tensor:
    starts = [0, *offsets[:-1]]
    return torch.stack([x[s:e].mean(0) for s, e in zip(starts, offsets, strict=True)])


def segment_expand(values: torch.Tensor, offsets: Sequence[int]) -> torch.Tensor:
    """(B, C) per-sample rows -> (N, C) by repeating each row over its sample's points."""
    starts = [0, *offsets[:-1]]
    sizes = torch.tensor([e - s for s, e in zip(starts, offsets, strict=True)], device=values.device)
    return torch.repeat_interleave(values, sizes, dim=0, output_size=int(offsets[-1]))


def build_level_plan(points: np.ndarray, *, strides: Sequence[int], nsample: Sequence[int],
                     self_neighbours: bool = True, laplacian: bool = False,
                     affinity: AffinityParams = AffinityParams(), radii: Sequence[float] | None = None,
                     fps_start: int = 0, interp_power: float = 1.0) -> list[dict]:
    """Precompute every index of a U-Net over one point set (outside autograd, once per sample).

    Level 0 is the input. Level l > 0 is an FPS subset of level l-1 with
    n_l = max(ceil(n_{l-1} / strides[l]), min(n_{l-1}, MIN_LEVEL_POINTS)) points: the floor keeps
    a few points at the coarsest levels of small inputs (with one point, relative positions are
    all zero and batch norm has nothing to normalise).

    Args:
        points: (N, 3) input positions (already normalised).
        strides: per level; strides[0] is ignored (level 0 is the input).
        nsample: neighbourhood size per level.
        self_neighbours: compute `nbr` (kNN of a level's points among themselves, self in
            column 0), used by the attention / EdgeConv layers of that level.
        laplacian: also compute L~ on those neighbourhoods (`geometry.affinity`, with
            affinity.k = nsample[l]).
        affinity: sigma / eps / delta of the Laplacian prior.
        radii: optional ball radius per level (PointNet++): down-grouping neighbours farther
            than the radius are replaced by the nearest one (ball query semantics).
        fps_start: start index of FPS at every level (seeded by the caller).
        interp_power: inverse-distance power of the 3-NN interpolation (`three_nn_weights`).
    Returns:
        list of dicts of numpy arrays, one per level, keys:
          "orig" (n_l,) indices into level-0 points (level 0: arange),
          "nbr" (n_l, k_l) and "mask" (n_l, k_l) bool (False on columns that only pad a level
          with fewer than k_l points), "lap" (n_l, k_l) float32 when requested (0 on padding),
          level > 0 only: "down" (n_l, k_l) indices into level l-1 and "down_mask" (n_l, k_l)
          bool (False on padding columns of a level l-1 with fewer than k_l points), "up_idx"/"up_w" (n_{l-1}, 3)
          indices into level l and weights (interpolation from level l back to level l-1).
    """
    points = np.asarray(points, np.float64)
    levels: list[dict] = []
    orig = np.arange(len(points), dtype=np.int64)
    for level, (stride, k) in enumerate(zip(strides, nsample, strict=True)):
        entry: dict = {}
        if level > 0:
            prev_orig = levels[-1]["orig"]
            prev_pts = points[prev_orig]
            n_new = max(min(len(prev_orig), MIN_LEVEL_POINTS), int(np.ceil(len(prev_orig) / stride)))
            sample = farthest_point_sample(prev_pts, n_new, start=fps_start % len(prev_orig)).numpy()
            orig = prev_orig[sample]
            new_pts = points[orig]
            dist, down = knn_numpy(prev_pts, k, new_pts)
            if radii is not None:
                down = np.where(dist <= radii[level], down, down[:, :1])
            entry["down"] = down
            entry["down_mask"] = neighbour_mask(len(orig), len(prev_orig), k)
            entry["up_idx"], entry["up_w"] = three_nn_weights(new_pts, prev_pts, power=interp_power)
        entry["orig"] = orig
        level_pts = points[orig]
        if self_neighbours:
            if laplacian:
                nbr, lap, _ = knn_gaussian_affinity(level_pts, AffinityParams(
                    k=k, sigma=affinity.sigma, eps=affinity.eps, delta=affinity.delta))
                entry["nbr"] = _pad_columns(nbr, k)
                entry["lap"] = np.where(neighbour_mask(len(orig), len(orig), k), _pad_columns(lap, k),
                                        0.0).astype(np.float32)
            else:
                entry["nbr"] = knn_numpy(level_pts, k)[1]
            entry["mask"] = neighbour_mask(len(orig), len(orig), k)
        levels.append(entry)
    return levels


def collate_plans(plans: Sequence[list[dict]]) -> tuple[list[dict], list[list[int]]]:
    """Concatenate per-sample plans into one batch, offsetting indices.

    The plans hold numpy arrays, or torch tensors already on the training device (then the
    batch is assembled there, with no host-to-device copy per step).

    Returns:
        levels: list of dicts of torch tensors ("orig" offset into the batch's level-0 rows).
        offsets: per level, cumulative point counts per sample (for per-sample pooling), Python
            ints (a compiled network then reads them as constants of the batch's shape).
    """
    n_levels = len(plans[0])
    sizes = [[len(plan[level]["orig"]) for plan in plans] for level in range(n_levels)]
    starts = [np.concatenate([[0], np.cumsum(s)[:-1]]).astype(int) for s in sizes]
    out = []
    for level in range(n_levels):
        entry = {}
        for key in plans[0][level]:
            parts = []
            for b, plan in enumerate(plans):
                value = plan[level][key]
                if key in ("nbr", "up_idx"):
                    value = value + int(starts[level][b])  # both index level l
                elif key == "down":
                    value = value + int(starts[level - 1][b])
                elif key == "orig":
                    value = value + int(starts[0][b])
                parts.append(value)
            entry[key] = (torch.cat(parts, 0) if torch.is_tensor(parts[0])
                          else torch.from_numpy(np.concatenate(parts, 0)))
        out.append(entry)
    offsets = [[int(v) for v in np.cumsum(s)] for s in sizes]
    return out, offsets
