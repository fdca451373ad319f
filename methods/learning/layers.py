"""Small shared building blocks (batch norm over any leading dims, MLP stacks)."""
from __future__ import annotations

from typing import Sequence

import torch
from torch import nn

from methods.learning import distributed


class BN(nn.BatchNorm1d):
    """BatchNorm1d over the last dimension of a tensor of any rank (rows = all leading dims).

    In training mode under data-parallel training (`methods.learning.distributed`) the batch
    statistics are those of the rows of every rank together, so W processes normalise
    exactly as one process with the whole batch does (torch's SyncBatchNorm does not run on
    CPU / gloo).
    """

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # type: ignore[override]
        shape = x.shape
        rows = x.reshape(-1, shape[-1])
        if self.training and distributed.current().distributed:
            return self._synced(rows).reshape(shape)
        return super().forward(rows).reshape(shape)

    def _synced(self, rows: torch.Tensor) -> torch.Tensor:
        """Batch norm of (n, C) rows with mean and (biased) variance summed over the ranks, in two
        passes (mean, then the centred squares); gradients flow through both sums."""
        weight = distributed.rows_weight()
        count = torch.tensor([rows.shape[0] * weight], dtype=rows.dtype, device=rows.device)
        totals = distributed.differentiable_sum(torch.cat([rows.sum(0) * weight, count]))
        n = totals[-1]
        mean = totals[:-1] / n
        centred = rows - mean
        var = distributed.differentiable_sum((centred * centred).sum(0) * weight) / n
        out = centred * torch.rsqrt(var + self.eps)
        if self.affine:
            out = out * self.weight + self.bias
        if self.track_running_stats:
            with torch.no_grad():
                self.num_batches_tracked.add_(1)
                factor = 1.0 / float(self.num_batches_tracked) if self.momentum is None else self.momentum
                self.running_mean.mul_(1 - factor).add_(mean.detach(), alpha=factor)
                unbiased = var.detach() * (n / (n - 1).clamp(min=1))
                self.running_var.mul_(1 - factor).add_(unbiased, alpha=factor)
        return out


def mlp(channels: Sequence[int], *, bias: bool = False, act: str = "relu", last_act: bool = True) -> nn.Sequential:
    """Linear-BN-activation stack; `last_act=False` leaves the last layer a plain Linear."""
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(channels[:-1], channels[1:])):
        final = i == len(channels) - 2
        if final and not last_act:
            layers.append(nn.Linear(a, b))
            break
        layers += [nn.Linear(a, b, bias=bias), BN(b),
                   nn.LeakyReLU(0.2) if act == "leaky" else nn.ReLU(inplace=True)]
    return nn.Sequential(*layers)
