"""PointNet++ SSG, segmentation style, as a per-point regressor (Qi et al. 2017; docs/protocol.md section 7).

Set abstraction: FPS to n/stride centroids, ball query (radius r, nsample neighbours) on the
previous level, shared MLP on cat(p_j - p_c, x_j), max-pool. Feature propagation: 3-NN
inverse-distance interpolation + skip features, shared MLP. Head: Linear-BN-ReLU-Dropout-
Linear(1). BatchNorm statistics of a set abstraction count only the real neighbours of a
level with fewer points than nsample (`layers.BN`). Ball query is emulated on a KD-tree kNN
[suite choice]: the nsample nearest points, those beyond the radius replaced by the nearest one
(the reference fills with the first point found, which is not necessarily the nearest). Indices
come from the precomputed level plan.
Widths follow the reference semseg SSG (SA [32,32,64] .. [256,256,512], FP [256,256] ..
[128,128,128]), times a `width` multiplier.
"""
from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from methods.learning.layers import mlp
from methods.learning.ops import gather, interpolate

SA_MLPS = ((32, 32, 64), (64, 64, 128), (128, 128, 256), (256, 256, 512))
FP_MLPS = ((256, 256), (256, 256), (256, 128), (128, 128, 128))  # coarsest first


def _scale(channels: Sequence[int], width: float) -> list[int]:
    return [max(4, int(round(c * width))) for c in channels]


class PointNet2Net(nn.Module):
    def __init__(self, in_extra: int, *, n_sa: int = 4, width: float = 1.0, dropout: float = 0.5) -> None:
        super().__init__()
        sa_mlps = [_scale(m, width) for m in SA_MLPS[:n_sa]]
        fp_mlps = [_scale(m, width) for m in FP_MLPS[len(FP_MLPS) - n_sa:]]
        self.sa = nn.ModuleList()
        dims = [in_extra]
        c = in_extra
        for channels in sa_mlps:
            self.sa.append(mlp([c + 3, *channels]))
            c = channels[-1]
            dims.append(c)
        self.fp = nn.ModuleList()
        for i, channels in enumerate(fp_mlps):  # from the coarsest level down
            skip = dims[n_sa - 1 - i]
            self.fp.append(mlp([c + skip, *channels]))
            c = channels[-1]
        self.head = nn.Sequential(*mlp([c, c]), nn.Dropout(dropout), nn.Linear(c, 1))

    def forward(self, batch: dict) -> torch.Tensor:
        levels = batch["levels"]
        x = batch["extra"]
        feats = [x]
        for i, sa in enumerate(self.sa):
            prev, lv = levels[i], levels[i + 1]
            rel = gather(prev["p"], lv["down"]) - lv["p"].unsqueeze(1)
            grouped = torch.cat([rel, gather(x, lv["down"])], -1) if x.shape[1] else rel
            x = sa(grouped, lv.get("down_mask")).max(1).values
            feats.append(x)
        n_sa = len(self.sa)
        for i, fp in enumerate(self.fp):
            coarse = levels[n_sa - i]
            up = interpolate(x, coarse["up_idx"], coarse["up_w"])
            skip = feats[n_sa - 1 - i]
            x = fp(torch.cat([up, skip], -1) if skip.shape[1] else up)
        return self.head(x).squeeze(-1)
