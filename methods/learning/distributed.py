"""Data-parallel training across processes: torch DistributedDataParallel, gloo on CPU, nccl on CUDA.

Launched by `torchrun --nproc-per-node N -m bench train ...` (`init_from_env` reads torchrun's
RANK / WORLD_SIZE / LOCAL_RANK); a single process is a world of one and nothing here changes
what it computes.

How a world of W processes reproduces one process with the same global batch B:
- every rank builds the same global batch of step s (the same seeded order) and trains on its
  contiguous share (`shard`); augmentation draws are made for the whole global batch, so each
  mesh gets the draw it gets in one process;
- BatchNorm statistics are summed over the ranks (`methods.learning.layers.BN`), so every
  layer normalises by the statistics of the whole global batch;
- each rank's mean loss is weighted by its share of the batch (`loss_weight`), so DDP's
  average of the gradients is the gradient of the global batch's mean loss;
- a rank left without a mesh (a last batch of an epoch smaller than W) runs a copy of the
  batch's first mesh with weight 0 and no part in the BatchNorm statistics (`idle_rank`).
What stays different: dropout masks (drawn per rank) and the order of floating-point sums.
"""
from __future__ import annotations

import os
from collections.abc import Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import torch
import torch.distributed as dist


@dataclass(frozen=True)
class World:
    """This process's place among the training processes."""

    rank: int = 0
    size: int = 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        return self.size > 1


def current() -> World:
    """The world of an initialised process group, else a world of one."""
    if dist.is_available() and dist.is_initialized():
        return World(dist.get_rank(), dist.get_world_size())
    return World()


def init_from_env(device: str = "auto") -> World:
    """Join the process group torchrun describes in the environment (WORLD_SIZE > 1): nccl when
    this rank trains on CUDA (its device is cuda:LOCAL_RANK), gloo otherwise."""
    size = int(os.environ.get("WORLD_SIZE", "1"))
    if size <= 1 or dist.is_initialized():
        return current()
    cuda = device == "cuda" or (device == "auto" and torch.cuda.is_available())
    if cuda:
        torch.cuda.set_device(int(os.environ.get("LOCAL_RANK", "0")))
    dist.init_process_group(backend="nccl" if cuda else "gloo")
    return current()


def shard(items: Sequence, world: World) -> tuple[list, bool]:
    """This rank's contiguous share of a global batch, and whether it is idle.

    Shares differ by at most one item; an idle rank (more ranks than items) gets the first
    item, to run with weight 0.
    """
    items = list(items)
    base, extra = divmod(len(items), world.size)
    start = world.rank * base + min(world.rank, extra)
    share = items[start:start + base + (world.rank < extra)]
    return (share, False) if share else (items[:1], True)


def loss_weight(n_local: int, n_global: int, world: World, idle: bool) -> float:
    """Factor on a rank's mean loss so that DDP's gradient average is the global mean's gradient."""
    return 0.0 if idle else n_local * world.size / n_global


_IDLE = False


@contextmanager
def idle_rank(idle: bool):
    """While active, this rank's rows count for nothing in the summed BatchNorm statistics."""
    global _IDLE
    previous, _IDLE = _IDLE, bool(idle)
    try:
        yield
    finally:
        _IDLE = previous


def rows_weight() -> float:
    """1 for a rank that holds meshes of the batch, 0 for an idle one (see `idle_rank`)."""
    return 0.0 if _IDLE else 1.0


def all_reduce_sum(values: Sequence[float]) -> list[float]:
    """Element-wise sum over the ranks of a few float64 numbers (identity in a world of one)."""
    if not current().distributed:
        return [float(v) for v in values]
    t = torch.tensor([float(v) for v in values], dtype=torch.float64)
    if dist.get_backend() == "nccl":
        t = t.cuda()
    dist.all_reduce(t)
    return t.cpu().tolist()


def differentiable_sum(tensor: torch.Tensor) -> torch.Tensor:
    """Sum of `tensor` over the ranks, with the sum of the gradients over the ranks as its
    backward (torch's functional collective)."""
    from torch.distributed import _functional_collectives as collectives

    group = dist.group.WORLD
    assert group is not None
    return collectives.wait_tensor(collectives.all_reduce(tensor, "sum", group))


def broadcast(value: Any, src: int = 0) -> Any:
    """`value` of rank `src` on every rank (any picklable object)."""
    if not current().distributed:
        return value
    box = [value]
    dist.broadcast_object_list(box, src=src)
    return box[0]


def gather_to_main(values: list) -> list | None:
    """Every rank's list, concatenated in rank order, on rank 0 (None elsewhere)."""
    world = current()
    if not world.distributed:
        return list(values)
    if not world.is_main:
        dist.gather_object(list(values), None, dst=0)
        return None
    parts: list[Any] = [None] * world.size
    dist.gather_object(list(values), parts, dst=0)
    return [v for part in parts for v in part]


def barrier() -> None:
    if current().distributed:
        dist.barrier()


def wrap(model: torch.nn.Module, device: torch.device) -> torch.nn.Module:
    """`model` in DistributedDataParallel in a world of several processes, else as it is.

    Buffers are not synchronised at each forward: the summed BatchNorm statistics already keep
    them equal on every rank.
    """
    if not current().distributed:
        return model
    from torch.nn.parallel import DistributedDataParallel

    ids = [device.index if device.index is not None else torch.cuda.current_device()] if device.type == "cuda" \
        else None
    return DistributedDataParallel(model, device_ids=ids, forward_sync_buffers=False)
