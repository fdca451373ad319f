"""A network's capacity as the comparison tables state it: trainable parameters and the
floating-point operations of one forward pass over one mesh at the profile's point count.

FLOPs are counted by torch's own `torch.utils.flop_counter.FlopCounterMode`, which counts the
dense kernels (matrix products, convolutions, attention): 2 per multiply-add. Gathers, kNN
searches, farthest-point sampling and element-wise ops are not counted, so the figure is the
arithmetic a network does, not its time (`bench profile` times it). The count depends only on
the tensor shapes, so it is the same on every machine.
"""
from __future__ import annotations

import torch

from methods.learning.config import LearnConfig
from methods.learning.data import make_batch


def parameter_count(net: torch.nn.Module) -> int:
    """Trainable parameters of `net`."""
    return int(sum(p.numel() for p in net.parameters() if p.requires_grad))


@torch.no_grad()
def forward_flops(cfg: LearnConfig, net: torch.nn.Module, item: dict, device: torch.device) -> int:
    """FLOPs of one eval-mode forward pass of `net` over the prepared mesh `item` (its
    `max_points`-capped input), the weights and BatchNorm statistics left untouched."""
    from torch.utils.flop_counter import FlopCounterMode

    was_training = net.training
    net.eval()
    try:
        batch = make_batch(cfg, [item], device)
        with FlopCounterMode(display=False) as counter:
            net(batch)
        return int(counter.get_total_flops())
    finally:
        net.train(was_training)


def capacity_record(cfg: LearnConfig, net: torch.nn.Module, items: list[dict], device: torch.device) -> dict:
    """{"parameters", "forward_flops", "flops_points"}: the parameter count and the forward FLOPs
    on the first of `items` with the most input points (the profile's `max_points` on meshes
    larger than it), and that point count."""
    if not items:
        return {"parameters": parameter_count(net), "forward_flops": None, "flops_points": None}
    sizes = [int(it["pos"].shape[0]) for it in items]
    largest = max(range(len(items)), key=lambda i: (sizes[i], -i))
    return {"parameters": parameter_count(net), "forward_flops": forward_flops(cfg, net, items[largest], device),
            "flops_points": sizes[largest]}
