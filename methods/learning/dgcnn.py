"""DGCNN, segmentation style, as a per-point regressor (Wang et al. 2019; docs/protocol.md section 7).

Three EdgeConv layers on cat(x_j - x_i, x_i) with k = 20 (widths [64,64], [64,64], [64] as in
the reference semseg), an embedding Linear(192, emb) + per-mesh global max, and a head
512-256-Dropout-1 on cat(global, local). The first kNN is on xyz (from the precomputed plan,
as the reference's dim9 path does); the later ones are dynamic, in feature space, computed per
mesh by `ops.knn_exhaustive` (exact, faiss on CPU) and outside autograd.
Activations LeakyReLU(0.2). Channel widths times a `width` multiplier, except the embedding,
whose width `emb` is taken as given.
"""
from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional

from methods.learning.layers import mlp
from methods.learning.ops import gather, knn_chunked, knn_exhaustive, segment_expand, segment_max


class EdgeConv(nn.Module):
    def __init__(self, c_in: int, channels: list[int]) -> None:
        super().__init__()
        self.mlp = mlp([2 * c_in, *channels], act="leaky")

    def forward(self, x: torch.Tensor, nbr: torch.Tensor) -> torch.Tensor:
        """x (N, C), nbr (N, k) -> (N, channels[-1]): max over j of MLP(cat(x_j - x_i, x_i)).

        The first Linear is applied per point, not per edge: W cat(x_j - x_i, x_i) =
        W_d x_j + (W_c - W_d) x_i, so only its (N, C_out) products are gathered.
        """
        weight = self.mlp[0].weight
        c = x.shape[1]
        w_diff, w_centre = weight[:, :c], weight[:, c:]
        edges = gather(functional.linear(x, w_diff), nbr) + functional.linear(x, w_centre - w_diff).unsqueeze(1)
        return self.mlp[1:](edges).max(1).values


def dynamic_knn(x: torch.Tensor, k: int, offsets, chunk: int | None = None) -> torch.Tensor:
    """kNN in feature space within each mesh of the batch; global row indices.

    `chunk` forces the blocked torch kNN with that block size (tests compare the two).
    """
    starts = [0, *offsets[:-1]]
    one = knn_exhaustive if chunk is None else (lambda f, kk: knn_chunked(f, kk, chunk=chunk))
    parts = [one(x[s:e].detach(), k) + s for s, e in zip(starts, offsets)]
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
        g = segment_max(self.emb(local), offsets)
        return self.head[1:](self._head_input(g, local, offsets)).squeeze(-1)

    def _head_input(self, g: torch.Tensor, local: torch.Tensor, offsets) -> torch.Tensor:
        """The head's first Linear on cat(global, local) without repeating the global rows.

        W cat(g, l) = W_g g + W_l l: the (B, emb) global part is multiplied once per mesh and
        then expanded, instead of once per point ((N, emb + local) x 512 was half the step).
        g (B, emb), local (N, local) -> (N, head width).
        """
        weight = self.head[0].weight
        emb = g.shape[1]
        return (functional.linear(local, weight[:, emb:])
                + segment_expand(functional.linear(g, weight[:, :emb]), offsets))
