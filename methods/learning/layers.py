"""Small shared building blocks (batch norm over any leading dims, MLP stacks).

A neighbourhood tensor (n, k, C) of a level with fewer than k points repeats its last real
neighbour to fill k columns; `BN` takes that level's (n, k) mask, and its training-mode
statistics are then those of the real rows only (the repeats are normalised with them).
Inside a compiled network (`methods.learning.compiled`) those statistics are taken as mask-weighted
sums over every row (`BN._weighted`): the same numbers up to float32 rounding, with no
data-dependent branch or shape, so the graph does not break at each masked layer.
"""
from __future__ import annotations

from collections.abc import Sequence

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

    def forward(self, x: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:  # type: ignore[override]
        """x (..., C); mask: bool over x's leading dims (..., ), True on the rows that count
        for the batch statistics (None: all)."""
        shape = x.shape
        rows = x.reshape(-1, shape[-1])
        compiling = torch.compiler.is_compiling() and not distributed.current().distributed
        if mask is not None and self.training and compiling:
            return self._weighted(rows, mask.reshape(-1)).reshape(shape)
        counted = None
        if mask is not None and self.training and not bool(mask.all()):
            counted = mask.reshape(-1)
        if self.training and (distributed.current().distributed or counted is not None):
            return self._synced(rows, counted).reshape(shape)
        return super().forward(rows).reshape(shape)

    def _synced(self, rows: torch.Tensor, counted: torch.Tensor | None = None) -> torch.Tensor:
        """Batch norm of (n, C) rows with mean and (biased) variance of the `counted` rows (all
        when None), summed over the ranks, in two passes (mean, then the centred squares);
        gradients flow through both sums. Every row is normalised."""
        weight = distributed.rows_weight()
        total = distributed.differentiable_sum if distributed.current().distributed else (lambda t: t)
        kept = rows if counted is None else rows[counted]
        count = torch.tensor([kept.shape[0] * weight], dtype=rows.dtype, device=rows.device)
        totals = total(torch.cat([kept.sum(0) * weight, count]))
        n = totals[-1]
        mean = totals[:-1] / n
        centred = rows - mean
        centred_kept = centred if counted is None else centred[counted]
        var = total((centred_kept * centred_kept).sum(0) * weight) / n
        return self._normalise(rows, centred, mean, var, n)

    def _weighted(self, rows: torch.Tensor, counted: torch.Tensor) -> torch.Tensor:
        """Training-mode batch norm of (n, C) rows with the mean and (biased) variance of the
        `counted` rows (n,) bool, as sums over all rows weighted 0 / 1: the statistics of
        `_synced(rows, counted)` in one process, with every shape independent of the mask."""
        weight = counted.to(rows.dtype).unsqueeze(1)
        n = weight.sum()
        mean = (rows * weight).sum(0) / n
        centred = rows - mean
        var = (centred * centred * weight).sum(0) / n
        return self._normalise(rows, centred, mean, var, n)

    def _normalise(self, rows: torch.Tensor, centred: torch.Tensor, mean: torch.Tensor, var: torch.Tensor,
                   n: torch.Tensor) -> torch.Tensor:
        """Every row normalised with (mean, var) of n counted rows; the running statistics updated."""
        out = centred * torch.rsqrt(var + self.eps)
        if self.affine:
            out = out * self.weight + self.bias
        if self.track_running_stats:
            assert self.num_batches_tracked is not None
            assert self.running_mean is not None and self.running_var is not None
            with torch.no_grad():
                self.num_batches_tracked.add_(1)
                factor = 1.0 / float(self.num_batches_tracked) if self.momentum is None else self.momentum
                self.running_mean.mul_(1 - factor).add_(mean.detach(), alpha=factor)
                unbiased = var.detach() * (n / (n - 1).clamp(min=1))
                self.running_var.mul_(1 - factor).add_(unbiased, alpha=factor)
        return out


class MaskedSequential(nn.Sequential):
    """nn.Sequential that hands a row mask to its `BN` layers (see the module docstring)."""

    def forward(self, x: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:  # type: ignore[override]
        for module in self:
            x = module(x, mask) if isinstance(module, BN) else module(x)
        return x


def mlp(channels: Sequence[int], *, bias: bool = False, act: str = "relu", last_act: bool = True
        ) -> MaskedSequential:
    """Linear-BN-activation stack; `last_act=False` leaves the last layer a plain Linear."""
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(channels[:-1], channels[1:], strict=True)):
        final = i == len(channels) - 2
        if final and not last_act:
            layers.append(nn.Linear(a, b))
            break
        layers += [nn.Linear(a, b, bias=bias), BN(b),
                   nn.LeakyReLU(0.2) if act == "leaky" else nn.ReLU(inplace=True)]
    return MaskedSequential(*layers)
