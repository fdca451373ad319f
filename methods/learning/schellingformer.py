"""SchellingFormer: a Point Transformer U-Net over face tokens with Laplacian matrix-guided
vector attention (docs/protocol.md section 6).

Layer by layer, following the Point Transformer segmentation network (Zhao et al. 2021):
- every attention layer: q, k, v linear projections; z_ij = q_i - k_j + pos(p_i - p_j) with
  pos = Linear(3,3)-BN-ReLU-Linear(3,C); z~_ij = Cat(z_ij, L~_ij); weight MLP with
  share_planes groups; softmax over the neighbours j per channel;
  y_i = sum_j alpha_ij (.) (v_j + pos_ij).
  [suite choices] the position encoding IS added to v_j, as in Point Transformer (the
  paper's formula writes v_j only). L~_ij enters after the weight MLP's first BN-ReLU, right
  before its first Linear(C+1, C/s), so the affinity is not rectified away. With
  ``laplacian=False`` the layer is plain Point Transformer vector attention (no L~ channel).
- transition down: FPS to n/stride + kNN grouping of cat(p_j - p_i, x_j) -> Linear-BN-ReLU
  -> max-pool; stride 1 is a Linear-BN-ReLU.
- transition up: 3-NN inverse-distance interpolation of the coarse features + the skip
  features (each through Linear-BN-ReLU); the coarsest one mixes in the per-mesh mean.
- head: Linear-BN-ReLU-Linear -> one saliency value per face (linear output).
Neighbour indices and L~ of a level come from the precomputed level plan (`ops.build_level_plan`),
shared by every layer of that level.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import cast

import torch
from torch import nn

from methods.learning.layers import BN, MaskedSequential, mlp
from methods.learning.ops import gather, interpolate, segment_expand, segment_mean


class LaplacianVectorAttention(nn.Module):
    def __init__(self, channels: int, share_planes: int = 8, laplacian: bool = True) -> None:
        super().__init__()
        if channels % share_planes:
            raise ValueError(f"channels {channels} not divisible by share_planes {share_planes}")
        self.channels, self.share, self.laplacian = channels, share_planes, laplacian
        mid = channels // share_planes
        self.q = nn.Linear(channels, channels)
        self.k = nn.Linear(channels, channels)
        self.v = nn.Linear(channels, channels)
        self.pos = MaskedSequential(nn.Linear(3, 3), BN(3), nn.ReLU(inplace=True), nn.Linear(3, channels))
        self.w_pre = MaskedSequential(BN(channels), nn.ReLU(inplace=True))
        self.w_mlp = MaskedSequential(nn.Linear(channels + int(laplacian), mid), BN(mid), nn.ReLU(inplace=True),
                                      nn.Linear(mid, mid))

    def forward(self, p: torch.Tensor, x: torch.Tensor, nbr: torch.Tensor, lap: torch.Tensor | None,
                mask: torch.Tensor | None = None) -> torch.Tensor:
        """p (n, 3), x (n, C), nbr (n, k) indices, lap (n, k) L~, mask (n, k) bool real neighbours -> (n, C)."""
        n, k = nbr.shape
        q, key, v = self.q(x), self.k(x), self.v(x)
        pos = self.pos(p.unsqueeze(1) - gather(p, nbr), mask)  # pos(p_i - p_j), (n, k, C)
        z = q.unsqueeze(1) - gather(key, nbr) + pos
        h = self.w_pre(z, mask)
        if self.laplacian:
            if lap is None:
                raise ValueError("laplacian attention needs the plan's L~ weights")
            h = torch.cat([h, lap.unsqueeze(-1).to(h.dtype)], -1)
        logits = self.w_mlp(h, mask)
        if mask is not None:  # padding columns of a level with fewer than k points take no weight
            logits = logits.masked_fill(~mask.unsqueeze(-1), float("-inf"))
        alpha = torch.softmax(logits, dim=1)  # over neighbours j, per channel group
        values = gather(v, nbr) + pos
        c, s = self.channels, self.share
        return (values.view(n, k, s, c // s) * alpha.unsqueeze(2)).sum(1).reshape(n, c)


class AttentionBlock(nn.Module):
    """Point Transformer residual block: Linear-BN-ReLU, attention, BN-ReLU, Linear-BN, + x, ReLU."""

    def __init__(self, channels: int, share_planes: int, laplacian: bool) -> None:
        super().__init__()
        self.pre = nn.Sequential(nn.Linear(channels, channels, bias=False), BN(channels), nn.ReLU(inplace=True))
        self.attn = LaplacianVectorAttention(channels, share_planes, laplacian)
        self.mid = nn.Sequential(BN(channels), nn.ReLU(inplace=True))
        self.post = nn.Sequential(nn.Linear(channels, channels, bias=False), BN(channels))
        self.act = nn.ReLU(inplace=True)

    def forward(self, p, x, nbr, lap, mask=None):
        y = self.post(self.mid(self.attn(p, self.pre(x), nbr, lap, mask)))
        return self.act(y + x)


class TransitionDown(nn.Module):
    def __init__(self, c_in: int, c_out: int, stride: int) -> None:
        super().__init__()
        self.stride = stride
        self.mlp = mlp([c_in + (3 if stride > 1 else 0), c_out])

    def forward(self, p_prev, x_prev, p_new, down, down_mask=None):
        if self.stride == 1:
            return self.mlp(x_prev)
        grouped = torch.cat([gather(p_prev, down) - p_new.unsqueeze(1), gather(x_prev, down)], -1)
        return self.mlp(grouped, down_mask).max(1).values


class TransitionUp(nn.Module):
    def __init__(self, c_coarse: int, c_fine: int | None = None) -> None:
        super().__init__()
        self.head = c_fine is None
        if c_fine is None:
            self.global_mlp = nn.Sequential(nn.Linear(c_coarse, c_coarse), nn.ReLU(inplace=True))
            self.local_mlp = mlp([2 * c_coarse, c_coarse], bias=False)
        else:
            self.fine_mlp = mlp([c_fine, c_fine], bias=False)
            self.coarse_mlp = mlp([c_coarse, c_fine], bias=False)

    def forward_head(self, x, offsets):
        g = segment_expand(self.global_mlp(segment_mean(x, offsets)), offsets)
        return self.local_mlp(torch.cat([x, g], -1))

    def forward(self, x_fine, x_coarse, up_idx, up_w):
        return self.fine_mlp(x_fine) + interpolate(self.coarse_mlp(x_coarse), up_idx, up_w)


class SchellingFormerNet(nn.Module):
    def __init__(self, in_channels: int, *, planes: Sequence[int] = (32, 64, 128, 256, 512),
                 strides: Sequence[int] = (1, 4, 4, 4, 4), blocks: Sequence[int] = (2, 3, 4, 6, 3),
                 dec_blocks: Sequence[int] = (1, 1, 1, 1, 1), share_planes: int = 8,
                 laplacian: bool = True) -> None:
        super().__init__()
        if not (len(planes) == len(strides) == len(blocks) == len(dec_blocks)):
            raise ValueError("planes, strides, blocks and dec_blocks need one entry per stage")
        self.laplacian = laplacian
        self.n_levels = len(planes)
        self.down = nn.ModuleList()
        self.enc = nn.ModuleList()
        c = in_channels
        for level, (width, stride, nb) in enumerate(zip(planes, strides, blocks, strict=True)):
            self.down.append(TransitionDown(c, width, stride if level else 1))
            # blocks counts the transition layer (Point Transformer convention)
            self.enc.append(nn.ModuleList([AttentionBlock(width, share_planes, laplacian)
                                           for _ in range(max(nb - 1, 0))]))
            c = width
        self.up = nn.ModuleList()
        self.dec = nn.ModuleList()
        for level in range(self.n_levels):
            coarser = planes[level + 1] if level + 1 < self.n_levels else None
            self.up.append(TransitionUp(planes[level]) if coarser is None else TransitionUp(coarser, planes[level]))
            self.dec.append(nn.ModuleList([AttentionBlock(planes[level], share_planes, laplacian)
                                           for _ in range(dec_blocks[level])]))
        self.head = nn.Sequential(*mlp([planes[0], planes[0]]), nn.Linear(planes[0], 1))

    def forward(self, batch: dict) -> torch.Tensor:
        levels, offsets = batch["levels"], batch["offsets"]
        x = batch["x"]
        skips = []
        for level in range(self.n_levels):
            lv = levels[level]
            if level == 0:
                x = self.down[0](None, x, None, None)
            else:
                x = self.down[level](levels[level - 1]["p"], x, lv["p"], lv["down"], lv.get("down_mask"))
            for block in cast(nn.ModuleList, self.enc[level]):
                x = block(lv["p"], x, lv["nbr"], lv.get("lap"), lv.get("mask"))
            skips.append(x)
        for level in reversed(range(self.n_levels)):
            lv = levels[level]
            if level == self.n_levels - 1:
                x = cast(TransitionUp, self.up[level]).forward_head(skips[level], offsets[level])
            else:
                coarse = levels[level + 1]
                x = self.up[level](skips[level], x, coarse["up_idx"], coarse["up_w"])
            for block in cast(nn.ModuleList, self.dec[level]):
                x = block(lv["p"], x, lv["nbr"], lv.get("lap"), lv.get("mask"))
        return self.head(x).squeeze(-1)
