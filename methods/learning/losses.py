"""Training losses (docs/protocol.md sections 6 and 7).

- `region_aware_loss`: L = (1 - lambda) * sum_{T_i > tau} (H_i - T_i)^2
  + lambda * sum_{T_i <= tau} (H_i - T_i)^2, tau = 0.015, lambda = 0.1.
  ``reduction="sum"`` is the paper's per-mesh sum (Eq. 11-12, the `paper` profile);
  [suite choice] ``"mean"`` divides each mesh's sum by its number of points n (the `quick`
  and `tiny` profiles, with the trainer's calibrated ``loss_scale``, see
  `methods.learning.config.CALIBRATED`). Either way the per-mesh losses are averaged
  over the meshes of a batch.
- `region_tau`: the threshold on a heat map of a given width. The paper's tau = 0.015 is a
  level of Chen et al. 2012's maps (sigma = 0.01 sqrt(area)); on a Gaussian map of sigma =
  s sqrt(area) the level at the same geodesic radius (2.9 x 0.01 sqrt(area)) is
  tau^((0.01 / s)^2): 0.627 on the suite's default maps (s = 0.03), where tau = 0.015 itself
  would mark a region three times wider (a third of the surface instead of a few percent).
- `per_point_bce`: the ordinary per-point loss of the plain baselines: BCE-with-logits on a
  binary GT (1 at GT vertices dilated by one ring by default) with a fixed positive weight,
  averaged per mesh, then over meshes.
"""
from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F


def _per_mesh(per_point: torch.Tensor, offsets: Sequence[int] | None, reduction: str) -> torch.Tensor:
    if reduction not in ("mean", "sum"):
        raise ValueError(f"unknown reduction {reduction!r}; choose 'mean' or 'sum'")
    if offsets is None:
        offsets = [per_point.shape[0]]
    starts = [0, *offsets[:-1]]
    parts = [per_point[s:e].sum() if reduction == "sum" else per_point[s:e].mean()
             for s, e in zip(starts, offsets, strict=True)]
    return torch.stack(parts).mean()


def region_tau(tau: float, map_sigma: float | None, reference_sigma: float | None) -> float:
    """The threshold on a map of sigma factor `map_sigma` that marks the region `tau` marks on
    maps of sigma factor `reference_sigma` (exp(-r^2 / 2 s^2) at the same r); `tau` itself
    when either is None (a map shipped by the dataset is thresholded as is)."""
    if map_sigma is None or reference_sigma is None:
        return float(tau)
    return float(tau) ** ((float(reference_sigma) / float(map_sigma)) ** 2)


def region_aware_loss(pred: torch.Tensor, target: torch.Tensor, *, tau: float = 0.015, lam: float = 0.1,
                      reduction: str = "sum", offsets: Sequence[int] | None = None,
                      in_region: torch.Tensor | None = None) -> torch.Tensor:
    """Region-aware squared error of the SPHM framework / SchellingFormer (paper Eq. 11-12).

    Args:
        pred, target: (N,) predictions H and targets T (targets in [0, 1]).
        offsets: cumulative point counts of the meshes in the batch (None: one mesh).
        in_region: (N,) bool, T_i > tau per point, given when the batch's meshes have
            thresholds of their own (`region_tau`); None: ``target > tau``.
    """
    inside = target > tau if in_region is None else in_region
    weight = torch.where(inside, 1.0 - lam, lam)
    return _per_mesh(weight * (pred - target) ** 2, offsets, reduction)


def per_point_bce(logits: torch.Tensor, target: torch.Tensor, *, pos_weight: float = 10.0,
                  offsets: Sequence[int] | None = None) -> torch.Tensor:
    per_point = F.binary_cross_entropy_with_logits(
        logits, target, pos_weight=torch.tensor(float(pos_weight), dtype=logits.dtype), reduction="none")
    return _per_mesh(per_point, offsets, "mean")
