"""MeshCNN, the segmentation encoder-decoder, as a per-vertex regressor (Hanocka et al. 2019,
"MeshCNN: A Network with an Edge", sections 3-4; docs/protocol.md section 7).

- `MeshConv` (section 3.2, Eq. 1-2): for edge e with neighbours (a, b, c, d) the symmetric
  inputs (e, |a - c|, a + c, |b - d|, b + d), invariant to the two orderings (a, b, c, d) and
  (c, d, a, b), then a learned linear map (the reference's 1 x 5 convolution); absent neighbours
  (boundary) read zeros.
- Mesh pooling (section 3.3) by edge collapses in increasing order of the features' L2 norm,
  keeping the surface a 2-manifold (`meshcnn_pool.pool_edges`), the pooled edge taking the mean
  feature of the edges merged into it; unpooling (section 3.4) gives each pre-pool edge the
  feature of the edges it was merged into.
- The U-Net of the reference's segmentation network ("meshunet"): down blocks of a MeshConv and
  `blocks` residual MeshConvs, each followed by instance normalisation over the mesh's edges and
  a ReLU, then a pool to `pool[k]` x the mesh's input edges (COSEG's 2,280 -> 1,800 -> 1,350 ->
  600 by default); up blocks of a MeshConv, the unpool, the skip features of the same
  resolution concatenated, a MeshConv and the residual MeshConvs.
- [suite choice] the head is one MeshConv to a single channel per edge (the reference's last
  block ends in normalisation and ReLU for class scores; a regressed logit needs neither); the
  edge values are averaged at each vertex of the simplified mesh, so the output is per vertex
  (`meshcnn_data` carries it to the full mesh).

Pooling is data-dependent and runs per mesh on the host (Python over the edges of each mesh, one
call per pool level and mesh); the convolutions run on the batch's concatenated edges.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from torch.nn import functional

from methods.learning.meshcnn_mesh import N_EDGE_FEATURES, EdgeTopology
from methods.learning.meshcnn_pool import pool_edges


@dataclass
class EdgeLevel:
    """The edge meshes of a batch at one resolution.

    Attributes:
        topologies: one `EdgeTopology` per mesh (E_m edges).
        gemm: (E, 4) int64 neighbours into the batch's concatenated edges, E (one past the last
            edge, the zero row) where absent.
        segment: (E,) int64 mesh of each edge.
        starts: (B + 1,) edge offsets of the meshes.
    """

    topologies: list[EdgeTopology]
    gemm: torch.Tensor
    segment: torch.Tensor
    starts: np.ndarray

    @classmethod
    def of(cls, topologies: Sequence[EdgeTopology], device: torch.device) -> EdgeLevel:
        counts = [t.n_edges for t in topologies]
        starts = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        total = int(starts[-1])
        gemm = np.concatenate([np.where(t.gemm >= 0, t.gemm + s, total) for t, s in zip(topologies, starts,
                                                                                         strict=False)])
        segment = np.repeat(np.arange(len(topologies)), counts)
        return cls(list(topologies), torch.from_numpy(gemm.astype(np.int64)).to(device),
                   torch.from_numpy(segment.astype(np.int64)).to(device), starts)

    @property
    def n_edges(self) -> int:
        return int(self.starts[-1])


def symmetric_neighbourhood(x: torch.Tensor, level: EdgeLevel) -> torch.Tensor:
    """MeshConv's inputs (section 3.2, Eq. 2): x (E, C) -> (E, 5 C) cat(e, |a - c|, a + c, |b - d|,
    b + d), absent neighbours zero."""
    padded = torch.cat([x, x.new_zeros(1, x.shape[1])], 0)
    a, b, c, d = padded[level.gemm].unbind(1)
    return torch.cat([x, (a - c).abs(), a + c, (b - d).abs(), b + d], 1)


class MeshConv(nn.Module):
    """Hanocka et al. 2019, Eq. 1: e' = k_0 e + k_1 |a - c| + k_2 (a + c) + k_3 |b - d| + k_4 (b + d)
    with (C_out, C_in) kernels k_i, one Linear over the five stacked inputs. (E, C_in) -> (E, C_out)."""

    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__()
        self.linear = nn.Linear(5 * c_in, c_out)
        nn.init.xavier_normal_(self.linear.weight)  # the reference's weight_init
        nn.init.zeros_(self.linear.bias)

    def forward(self, x: torch.Tensor, level: EdgeLevel) -> torch.Tensor:
        return self.linear(symmetric_neighbourhood(x, level))


def instance_norm(x: torch.Tensor, level: EdgeLevel, eps: float = 1e-5) -> torch.Tensor:
    """Per-mesh, per-channel normalisation over the mesh's edges (the reference's
    InstanceNorm2d without affine parameters). x (E, C) -> (E, C)."""
    n_meshes = len(level.topologies)
    count = torch.bincount(level.segment, minlength=n_meshes).clamp(min=1).to(x.dtype)[:, None]
    mean = x.new_zeros(n_meshes, x.shape[1]).index_add_(0, level.segment, x) / count
    centred = x - mean[level.segment]
    var = x.new_zeros(n_meshes, x.shape[1]).index_add_(0, level.segment, centred * centred) / count
    return centred * torch.rsqrt(var[level.segment] + eps)


class ResidualConvs(nn.Module):
    """A MeshConv then `blocks` residual MeshConvs, each normalised and rectified (the reference's
    DownConv / UpConv body). (E, C_in) -> (E, C_out)."""

    def __init__(self, c_in: int, c_out: int, blocks: int) -> None:
        super().__init__()
        self.first = MeshConv(c_in, c_out)
        self.rest = nn.ModuleList([MeshConv(c_out, c_out) for _ in range(blocks)])

    def forward(self, x: torch.Tensor, level: EdgeLevel) -> torch.Tensor:
        x = functional.relu(instance_norm(self.first(x, level), level))
        for conv in self.rest:
            x = functional.relu(instance_norm(conv(x, level), level) + x)
        return x


@dataclass
class Pooled:
    """One pool step of a batch: the coarser level and the group membership pairs (global
    indices): coarse edge `rows[m]` holds fine edge `cols[m]`."""

    level: EdgeLevel
    rows: torch.Tensor
    cols: torch.Tensor


def pool(x: torch.Tensor, level: EdgeLevel, targets: Sequence[int]) -> Pooled:
    """Collapse each mesh's edges to its target count in the order of its features' squared norm
    (section 3.3; `meshcnn_pool.pool_edges`). x (E, C) at `level`, targets one per mesh."""
    priority = (x.detach() ** 2).sum(1).double().cpu().numpy()
    results, rows, cols = [], [], []
    coarse_start = 0
    for m, topology in enumerate(level.topologies):
        start, stop = int(level.starts[m]), int(level.starts[m + 1])
        result = pool_edges(topology, priority[start:stop], int(targets[m]))
        results.append(result.topology)
        rows.append(result.group_rows + coarse_start)
        cols.append(result.group_cols + start)
        coarse_start += result.topology.n_edges
    coarse = EdgeLevel.of(results, x.device)
    return Pooled(coarse, torch.from_numpy(np.concatenate(rows)).to(x.device),
                  torch.from_numpy(np.concatenate(cols)).to(x.device))


def group_mean(values: torch.Tensor, into: torch.Tensor, source: torch.Tensor, n_out: int) -> torch.Tensor:
    """out[i] = mean of values[source[m]] over the pairs m with into[m] = i. (n_in, C) -> (n_out, C)."""
    total = values.new_zeros(n_out, values.shape[1]).index_add_(0, into, values.index_select(0, source))
    count = torch.bincount(into, minlength=n_out).clamp(min=1).to(values.dtype)[:, None]
    return total / count


def pool_features(x: torch.Tensor, pooled: Pooled) -> torch.Tensor:
    """Each pooled edge's feature: the mean over its group (section 3.3). (E, C) -> (E', C)."""
    return group_mean(x, pooled.rows, pooled.cols, pooled.level.n_edges)


def unpool_features(x: torch.Tensor, pooled: Pooled, n_fine: int) -> torch.Tensor:
    """Each pre-pool edge's feature: the mean of the pooled edges whose group holds it (section
    3.4). (E', C) -> (E, C)."""
    return group_mean(x, pooled.cols, pooled.rows, n_fine)


def edges_to_vertices(values: torch.Tensor, level: EdgeLevel, n_vertices: Sequence[int]) -> torch.Tensor:
    """(E,) per-edge values -> (sum V_m,) mean over each vertex's incident edges, per mesh in
    batch order (0 at a vertex with no edge)."""
    vertex_starts = np.concatenate([[0], np.cumsum(n_vertices)]).astype(np.int64)
    ends = np.concatenate([t.edges + vertex_starts[m] for m, t in enumerate(level.topologies)])
    ends_t = torch.from_numpy(ends.reshape(-1)).to(values.device)
    total = int(vertex_starts[-1])
    summed = values.new_zeros(total).index_add_(0, ends_t, values.repeat_interleave(2))
    count = torch.bincount(ends_t, minlength=total).clamp(min=1).to(values.dtype)
    return summed / count


class MeshCNNNet(nn.Module):
    """MeshCNN's segmentation U-Net with a one-channel head (module docstring).

    forward(batch): batch["x"] (E, 5) edge features, batch["topologies"] one `EdgeTopology` per
    mesh, batch["n_vertices"] per mesh -> (sum V_m,) one value per simplified vertex.
    """

    def __init__(self, channels: Sequence[int] = (32, 64, 128, 256), pool_fractions: Sequence[float] = (
            0.79, 0.59, 0.26), blocks: int = 3, in_channels: int = N_EDGE_FEATURES) -> None:
        super().__init__()
        channels = [int(c) for c in channels]
        if len(pool_fractions) != len(channels) - 1:
            raise ValueError(f"MeshCNN: {len(channels)} widths need {len(channels) - 1} pool levels, "
                             f"got {len(pool_fractions)}")
        if any(not 0.0 < f <= 1.0 for f in pool_fractions) or list(pool_fractions) != sorted(pool_fractions,
                                                                                             reverse=True):
            raise ValueError(f"MeshCNN: pool fractions must decrease within (0, 1], got {tuple(pool_fractions)}")
        self.pool_fractions = tuple(float(f) for f in pool_fractions)
        widths = [in_channels, *channels]
        self.down = nn.ModuleList([ResidualConvs(widths[i], widths[i + 1], blocks) for i in range(len(channels))])
        self.up_convs = nn.ModuleList([MeshConv(channels[i], channels[i - 1]) for i in range(len(channels) - 1, 0, -1)])
        self.up_bodies = nn.ModuleList([ResidualConvs(2 * channels[i - 1], channels[i - 1], blocks)
                                        for i in range(len(channels) - 1, 0, -1)])
        self.head = MeshConv(channels[0], 1)

    def forward(self, batch: dict) -> torch.Tensor:
        x = batch["x"]
        level = EdgeLevel.of(batch["topologies"], x.device)
        first = level
        input_edges = np.diff(level.starts)
        skips: list[tuple[torch.Tensor, EdgeLevel, Pooled]] = []
        for k, block in enumerate(self.down):
            x = block(x, level)
            if k < len(self.pool_fractions):
                targets = np.maximum(1, np.round(self.pool_fractions[k] * input_edges)).astype(int).tolist()
                pooled = pool(x, level, targets)
                skips.append((x, level, pooled))
                x, level = pool_features(x, pooled), pooled.level
        for up_conv, body, (skip, fine, pooled) in zip(self.up_convs, self.up_bodies, reversed(skips), strict=True):
            x = unpool_features(up_conv(x, level), pooled, fine.n_edges)
            level = fine
            x = body(torch.cat([x, skip], 1), level)
        edge_values = self.head(x, first).squeeze(1)
        return edges_to_vertices(edge_values, first, batch["n_vertices"])
