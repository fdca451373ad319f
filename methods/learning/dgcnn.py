"""DGCNN, segmentation style, as a per-point regressor (Wang et al. 2019; PROTOCOL section 7).

Three EdgeConv layers on cat(x_j - x_i, x_i) with k = 20 (widths [64,64], [64,64], [64] as in
the reference semseg), an embedding Linear(192, emb) + per-mesh global max, and a head
512-256-Dropout-1 on cat(global, local). The first kNN is on xyz (from the precomputed plan,
as the reference's dim9 path does); the later ones are dynamic, in feature space, computed per
mesh by `ops.knn_chunked` (blocks of queries, never an N x N matrix) and outside autograd.
Activations LeakyReLU(0.2). Channel widths times a `width` multiplier, except the embedding,
whose width `emb` is taken as given.
"""
from __future__ import annotations

import torch
from torch import nn

from methods.learning.layers import mlp
from methods.learning.ops import gather, knn_chunked, segment_expand, segment_max


class EdgeConv(nn.Module):
    def __init__(self, c_in: int, channels: list[int]) -> None:
        super().__init__()
        self.mlp = mlp([2 * c_in, *channels], act="leaky")

    def forward(self, x: torch.Tensor, nbr: torch.Tensor) -> torch.Tensor:
        xi = x.unsqueeze(1).expand(-1, nbr.shape[1], -1)
        return self.mlp(torch.cat([gather(x, nbr) - xi, xi], -1)).max(1).values


def dynamic_knn(x: torch.Tensor, k: int, offsets, chunk: int = 1024) -> torch.Tensor:
    """kNN in feature space within each mesh of the batch; global row indices."""
    starts = [0, *offsets[:-1]]
    parts = [knn_chunked(x[s:e].detach(), k, chunk=chunk) + s for s, e in zip(starts, offsets)]
    return torch.cat(parts, 0)


class DGCNNNet(nn.Module):
    def __init__(self, in_channels: int, *, k: int = 20, emb: int = 1024, width: float = 1.0,
                 dropout: float = 0.5) -> None:
        super().__init__()
        w = lambda c: max(4, int(round(c * width)))  # noqa: E731
        self.k = k
        self.ec1 = EdgeConv(in_channels, [w(64), w(64)])
        self.ec2 = EdgeConv(w(64), [w(64), w(64)])
        self.ec3 = EdgeConv(w(64), [w(64)])
        local = 3 * w(64)
        self.emb = mlp([local, emb], act="leaky")
        self.head = nn.Sequential(*mlp([emb + local, w(512), w(256)], act="leaky"), nn.Dropout(dropout),
                                  nn.Linear(w(256), 1))

    def forward(self, batch: dict) -> torch.Tensor:
        lv, offsets = batch["levels"][0], batch["offsets"][0]
        x = batch["x"]
        x1 = self.ec1(x, lv["nbr"])
        x2 = self.ec2(x1, dynamic_knn(x1, self.k, offsets))
        x3 = self.ec3(x2, dynamic_knn(x2, self.k, offsets))
        local = torch.cat([x1, x2, x3], -1)
        g = segment_expand(segment_max(self.emb(local), offsets), offsets)
        return self.head(torch.cat([g, local], -1)).squeeze(-1)
