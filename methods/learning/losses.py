"""Training losses (PROTOCOL sections 6 and 7).

- `region_aware_loss`: L = (1 - lambda) * sum_{T_i > tau} (H_i - T_i)^2
  + lambda * sum_{T_i <= tau} (H_i - T_i)^2, tau = 0.015, lambda = 0.1.
  ``reduction="sum"`` is the paper's per-mesh sum (Eq. 11-12, the `paper` profile);
  [suite choice] ``"mean"`` divides each mesh's sum by its number of points n (the `quick`
  and `tiny` profiles, with the trainer's ``loss_scale`` of 10, see
  `methods.learning.config.REGION_LOSS_SCALE`). Either way the per-mesh losses are averaged
  over the meshes of a batch.
- `per_point_bce`: the ordinary per-point loss of the plain baselines: BCE-with-logits on a
  binary GT (1 at GT vertices dilated by one ring by default) with a fixed positive weight,
  averaged per mesh, then over meshes.
"""
from __future__ import annotations

from typing import Sequence

import torch
import torch.nn.functional as F


def _per_mesh(per_point: torch.Tensor, offsets: Sequence[int] | None, reduction: str) -> torch.Tensor:
    if reduction not in ("mean", "sum"):
        raise ValueError(f"unknown reduction {reduction!r}; choose 'mean' or 'sum'")
    if offsets is None:
        offsets = [per_point.shape[0]]
    starts = [0, *offsets[:-1]]
    parts = [per_point[s:e].sum() if reduction == "sum" else per_point[s:e].mean()
             for s, e in zip(starts, offsets)]
    return torch.stack(parts).mean()


def region_aware_loss(pred: torch.Tensor, target: torch.Tensor, *, tau: float = 0.015, lam: float = 0.1,
                      reduction: str = "sum", offsets: Sequence[int] | None = None) -> torch.Tensor:
    """Region-aware squared error of the SPHM framework / SchellingFormer.

    Args:
        pred, target: (N,) predictions H and targets T (targets in [0, 1]).
        offsets: cumulative point counts of the meshes in the batch (None: one mesh).
    """
    weight = torch.where(target > tau, 1.0 - lam, lam)
    return _per_mesh(weight * (pred - target) ** 2, offsets, reduction)


def per_point_bce(logits: torch.Tensor, target: torch.Tensor, *, pos_weight: float = 10.0,
                  offsets: Sequence[int] | None = None) -> torch.Tensor:
    per_point = F.binary_cross_entropy_with_logits(
        logits, target, pos_weight=torch.tensor(float(pos_weight), dtype=logits.dtype), reduction="none")
    return _per_mesh(per_point, offsets, "mean")
