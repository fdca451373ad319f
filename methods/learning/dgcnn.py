"""DGCNN, segmentation style, as a per-point regressor (Wang et al. 2019; docs/protocol.md section 7).

Three EdgeConv layers on cat(x_j - x_i, x_i) with k = 20 (widths [64,64], [64,64], [64] as in
the reference semseg), an embedding Linear(192, emb) + per-mesh global max, and a head
512-256-Dropout-1 on cat(global, local). The first kNN is on xyz (from the precomputed plan,
as the reference's dim9 path does); the later ones are dynamic, in feature space, computed per
mesh by `ops.knn_exhaustive` (exact, faiss on CPU) and outside autograd.
Activations LeakyReLU(0.2). Channel widths times a `width` multiplier, except the embedding,
whose width `emb` is taken as given. EdgeConv's max over neighbours is computed without
(N, k, C) edge tensors by default (`EdgeConv.forward_pointwise`, `methods.learning.edge_reduce`);
the per-edge computation stays as `edgeconv="per_edge"`, the same function and parameters.
"""
from __future__ import annotations

from typing import cast

import torch
from torch import nn
from torch.nn import functional

from methods.learning.edge_reduce import edge_extreme, edge_mlp_extreme, edge_moments
from methods.learning.folded_bn import affine_from_moments, scale_sign
from methods.learning.layers import BN, mlp
from methods.learning.ops import gather, knn_chunked, knn_exhaustive, segment_expand, segment_max


class EdgeConv(nn.Module):
    """EdgeConv (Wang et al. 2019, Eq. 7 with the edge function of Eq. 8): x'_i = max_j
    MLP(cat(x_j - x_i, x_i)) over the k neighbours j of i, the MLP Linear-BN-LeakyReLU layers
    (`self.mlp`; its parameter names are those of the checkpoints).

    `implementation` picks how the same function is computed:
    - "pointwise" (default, `forward_pointwise`): no (N, k, C) tensor over all edges is built;
      edge values exist only for one block of points at a time (`edge_reduce.block_rows`) and
      none is kept for the backward pass;
    - "per_edge" (`forward_per_edge`): the (N, k, C) edge tensors through `self.mlp`.
    """

    IMPLEMENTATIONS = ("pointwise", "per_edge")

    def __init__(self, c_in: int, channels: list[int], implementation: str = "pointwise") -> None:
        super().__init__()
        if implementation not in self.IMPLEMENTATIONS:
            raise ValueError(f"unknown EdgeConv implementation {implementation!r}")
        self.mlp = mlp([2 * c_in, *channels], act="leaky")
        self.implementation = implementation

    def forward(self, x: torch.Tensor, nbr: torch.Tensor) -> torch.Tensor:
        """x (N, C), nbr (N, k) int64 -> (N, channels[-1])."""
        if self.implementation == "per_edge" or len(self.mlp) > 6:
            return self.forward_per_edge(x, nbr)
        return self.forward_pointwise(x, nbr)

    def _split_first_linear(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The first Linear per point: W cat(x_j - x_i, x_i) = W_d x_j + (W_c - W_d) x_i.
        x (N, C) -> A = x W_d^T, B = x (W_c - W_d)^T, (N, C_1) each; edge (i, j) has A_j + B_i."""
        weight = cast(nn.Linear, self.mlp[0]).weight
        c = x.shape[1]
        w_diff, w_centre = weight[:, :c], weight[:, c:]
        return functional.linear(x, w_diff), functional.linear(x, w_centre - w_diff)

    def forward_per_edge(self, x: torch.Tensor, nbr: torch.Tensor) -> torch.Tensor:
        """x (N, C), nbr (N, k) -> (N, channels[-1]): the (N, k, C_1) first-layer products are
        gathered and the rest of the MLP and the max run on (N, k, .) edge tensors."""
        a, b = self._split_first_linear(x)
        edges = gather(a, nbr) + b.unsqueeze(1)
        return self.mlp[1:](edges).max(1).values

    def forward_pointwise(self, x: torch.Tensor, nbr: torch.Tensor) -> torch.Tensor:
        """x (N, C), nbr (N, k) -> (N, channels[-1]), the same function without (N, k, C) tensors.

        LeakyReLU is increasing and a BatchNorm is the per-channel affine map scale * u + shift
        (`methods.learning.folded_bn`), increasing where gamma > 0 and decreasing where gamma < 0,
        so max_j act(BN(u_ij)) = act(BN(u_ij*)) with j* the argmax (gamma > 0) or argmin
        (gamma < 0) of u_ij over j, per channel. With u_ij = A_j + B_i (the split first Linear):
        - one layer: BN's batch moments over the N k edges come from `edge_moments`, j* from
          `edge_extreme` on A; the output act(scale (A_{j*} + B_i) + shift) is (N, C_1);
        - two layers: the first BN from `edge_moments`; the second Linear must see every edge
          (act is not linear), so `edge_mlp_extreme` evaluates z_ij = W_2 act(BN_1(u_ij)) block by
          block of points and returns z at the extreme j per channel with the moments of z;
          the second BN and act then run on (N, C_2).
        """
        a, b = self._split_first_linear(x)
        n, k = nbr.shape
        bn1, act = cast(BN, self.mlp[1]), cast(nn.LeakyReLU, self.mlp[2])
        moments: tuple[torch.Tensor | None, torch.Tensor | None] = (
            edge_moments(a, b, nbr) if bn1.training else (None, None))
        scale, shift = affine_from_moments(bn1, *moments, n * k, a.dtype)
        if len(self.mlp) == 3:
            rows = edge_extreme(a, nbr, scale_sign(bn1))
            picked = torch.gather(a, 0, rows) + b
            return act(picked * scale + shift)
        linear2, bn2, act2 = cast(nn.Linear, self.mlp[3]), cast(BN, self.mlp[4]), self.mlp[5]
        picked, total, squares = edge_mlp_extreme(a * scale, torch.addcmul(shift, b, scale), nbr,
                                                  act.negative_slope, linear2.weight,
                                                  scale_sign(bn2).to(a.dtype), bn2.training)
        scale2, shift2 = affine_from_moments(bn2, total, squares, n * k, a.dtype)
        return act2(picked * scale2 + shift2)


def dynamic_knn(x: torch.Tensor, k: int, offsets, chunk: int | None = None) -> torch.Tensor:
    """kNN in feature space within each mesh of the batch; global row indices.

    `chunk` forces the blocked torch kNN with that block size (tests compare the two).
    """
    starts = [0, *offsets[:-1]]
    one = knn_exhaustive if chunk is None else (lambda f, kk: knn_chunked(f, kk, chunk=chunk))
    parts = [one(x[s:e].detach(), k) + s for s, e in zip(starts, offsets, strict=True)]
    return torch.cat(parts, 0)


class DGCNNNet(nn.Module):
    def __init__(self, in_channels: int, *, k: int = 20, emb: int = 1024, width: float = 1.0,
                 dropout: float = 0.5, edgeconv: str = "pointwise") -> None:
        """`edgeconv`: the EdgeConv implementation ("pointwise" or "per_edge", the same function)."""
        super().__init__()
        w = lambda c: max(4, int(round(c * width)))  # noqa: E731
        self.k = k
        self.ec1 = EdgeConv(in_channels, [w(64), w(64)], edgeconv)
        self.ec2 = EdgeConv(w(64), [w(64), w(64)], edgeconv)
        self.ec3 = EdgeConv(w(64), [w(64)], edgeconv)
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
        weight = cast(nn.Linear, self.head[0]).weight
        emb = g.shape[1]
        return (functional.linear(local, weight[:, emb:])
                + segment_expand(functional.linear(g, weight[:, :emb]), offsets))
