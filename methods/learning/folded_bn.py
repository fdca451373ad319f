"""A BatchNorm layer as the per-channel affine map it applies, from the moments of its input.

BN(u) = gamma (u - mean) / sqrt(var + eps) + beta = scale * u + shift, with the batch's mean
and biased variance in training mode (and the running statistics updated exactly as
`torch.nn.BatchNorm1d` / `methods.learning.layers.BN` update them) and the running
statistics in eval mode. Given the rows' sums instead of the rows, EdgeConv can normalise the
N k edge values it never holds (`methods.learning.edge_reduce`). Under data-parallel training
the sums and the row count are summed over the ranks first, as `BN._synced` does.
"""
from __future__ import annotations

import torch

from methods.learning import distributed
from methods.learning.layers import BN


def scale_sign(bn: BN) -> torch.Tensor:
    """(C,) +-1: the sign of the scale gamma / sqrt(var + eps), i.e. of gamma (+1 where 0)."""
    weight = bn.weight.detach() if bn.affine else torch.ones(bn.num_features)
    return torch.where(weight < 0, -1.0, 1.0).to(weight.dtype)


def affine_from_moments(bn: BN, total: torch.Tensor | None, squares: torch.Tensor | None, rows: int,
                        dtype: torch.dtype) -> tuple[torch.Tensor, torch.Tensor]:
    """(scale, shift), (C,) each in `dtype`, of `bn` on rows whose float64 sums are
    `total` = sum u and `squares` = sum u^2 over `rows` rows (unused in eval mode).

    Training mode updates `bn`'s running statistics like one forward of `bn` on those rows.
    Gradients flow to `total`, `squares`, gamma and beta.
    """
    if bn.training or bn.running_mean is None:
        mean, var = _batch_moments(bn, total, squares, rows)
    else:
        assert bn.running_var is not None
        mean, var = bn.running_mean.double(), bn.running_var.double()
    scale = torch.rsqrt(var + bn.eps)
    if bn.affine:
        scale = scale * bn.weight.double()
    shift = -mean * scale
    if bn.affine:
        shift = shift + bn.bias.double()
    return scale.to(dtype), shift.to(dtype)


def _batch_moments(bn: BN, total, squares, rows: int):
    """Mean and biased variance (float64) of the batch's rows, summed over the ranks."""
    weight = distributed.rows_weight()
    count = torch.tensor([rows * weight], dtype=torch.float64)
    packed = torch.cat([total * weight, squares * weight, count])
    if distributed.current().distributed:
        packed = distributed.differentiable_sum(packed)
    c = bn.num_features
    n = packed[-1]
    mean = packed[:c] / n
    var = (packed[c:2 * c] / n - mean * mean).clamp(min=0.0)
    if bn.track_running_stats and bn.training:
        _update_running(bn, mean.detach(), var.detach(), n.detach())
    return mean, var


@torch.no_grad()
def _update_running(bn: BN, mean: torch.Tensor, var: torch.Tensor, n: torch.Tensor) -> None:
    """The running-statistics update of one training-mode forward (unbiased running variance)."""
    assert bn.num_batches_tracked is not None
    assert bn.running_mean is not None and bn.running_var is not None
    bn.num_batches_tracked.add_(1)
    factor = 1.0 / float(bn.num_batches_tracked) if bn.momentum is None else bn.momentum
    unbiased = var * (n / (n - 1).clamp(min=1))
    bn.running_mean.mul_(1 - factor).add_(mean.to(bn.running_mean.dtype), alpha=factor)
    bn.running_var.mul_(1 - factor).add_(unbiased.to(bn.running_var.dtype), alpha=factor)
