"""Small shared building blocks (batch norm over any leading dims, MLP stacks)."""
from __future__ import annotations

from typing import Sequence

import torch
from torch import nn


class BN(nn.BatchNorm1d):
    """BatchNorm1d over the last dimension of a tensor of any rank (rows = all leading dims)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # type: ignore[override]
        shape = x.shape
        return super().forward(x.reshape(-1, shape[-1])).reshape(shape)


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
