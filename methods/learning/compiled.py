"""The training step's network through torch.compile, network by network, opt in.

`SCHELLING_COMPILE` names the networks whose training forward and backward run compiled
(torch.compile, inductor): a comma-separated list of `COMPILABLE` models ("schellingformer",
"pointnet2", "schellingformer,pointnet2"); unset or empty, none (the default). The optimizer
step, validation, the precise-BN pass and prediction stay eager, on the same weights.

Only networks whose compiled quick-profile step measured at least 1.3 times faster than the
eager one are offered (`tests/benchmarks/compiled_step.py`, docs/protocol.md section 9):
SchellingFormer and PointNet++. DGCNN (its EdgeConv is already reduced by hand and its kNN is
faiss) and MeshCNN (half of its step is Python edge collapses on the host) measured slower or
under 1.3 times, and are refused. A plugin's own network (`LearnConfig.network`) and
data-parallel training (`methods.learning.distributed`: its batch-norm sums are collectives)
are never compiled.

What changes with it:
- Float results: the compiled kernels fuse and reorder float32 sums, and a masked batch norm
  takes its statistics as weighted sums (`layers.BN`), so the weights leave the eager ones in
  their last bits from the first step on (first-step loss 3.5e-7 to 2.7e-6 relative; 1e-3 for
  SchellingFormer at the quick profile, where the eager and compiled float32 forwards are 7e-3
  and 1e-3 off a float64 one), and training amplifies that as it amplifies any change of kernels. The compiled path is
  therefore one of the run's float kernels (`kernel_record`, in `provenance.float_kernels`
  through `bench.provenance`): a golden check compares trained entries only between runs with
  the same record, as between the same SIMD paths (docs/reproducibility.md).
- Determinism: on one thread a compiled fit repeats itself bit for bit, as an eager one does.
  Dropout draws torch's own random numbers (inductor's `fallback_random`), so the trainer's
  per-step reseeding gives the masks eager training draws.
- Time: the first step compiles: minutes on two busy cores with an empty inductor cache,
  seconds from inductor's on-disk cache, which later fits of the same network and shapes
  reuse. Shapes are static first; a batch of other shapes (meshes with fewer faces or
  vertices than `max_points`, an epoch's last batch when the training meshes do not fill it)
  compiles once more, with dynamic sizes. Code is generated for one thread count: measured
  on one thread (the quick profile's), slower on two busy cores.
"""
from __future__ import annotations

import os
from typing import Any

ENV = "SCHELLING_COMPILE"
COMPILABLE = ("schellingformer", "pointnet2")
BACKEND = "inductor"


def compile_unavailable() -> str | None:
    """Why torch.compile's CPU backend cannot train here, or None when it can: torch needs
    torch.compile, a C++ compiler (`$CXX`, else g++) on PATH and a vector instruction set for
    inductor's C++ kernels (with none, as under `ATEN_CPU_CAPABILITY=default` or on a CPU
    without one, torch 2.13's scalar code for these networks' reductions does not compile)."""
    import shutil

    import torch

    if not hasattr(torch, "compile"):
        return f"torch {torch.__version__} has no torch.compile"
    compiler = os.environ.get("CXX", "g++")
    if shutil.which(compiler) is None:
        return f"torch.compile's CPU backend needs a C++ compiler on PATH ({compiler} not found)"
    from torch._inductor.cpu_vec_isa import pick_vec_isa

    if not pick_vec_isa():
        return ("torch.compile's CPU backend has no vector instruction set here "
                f"(ATEN_CPU_CAPABILITY={os.environ.get('ATEN_CPU_CAPABILITY', 'unset')}), "
                "and its scalar kernels for these networks do not compile")
    return None


def compile_available() -> bool:
    """torch.compile's CPU backend can train here (`compile_unavailable` says why not)."""
    return compile_unavailable() is None


def compiled_networks() -> tuple[str, ...]:
    """The networks `SCHELLING_COMPILE` names, sorted; ValueError naming any other name, or
    saying why this machine cannot compile."""
    names = sorted({part.strip() for part in os.environ.get(ENV, "").split(",") if part.strip()})
    refused = [n for n in names if n not in COMPILABLE]
    if refused:
        raise ValueError(f"{ENV}: {', '.join(refused)} cannot be compiled (measured no faster); "
                         f"choose from {', '.join(COMPILABLE)}")
    reason = compile_unavailable() if names else None
    if reason:
        raise ValueError(f"{ENV}: {reason}; unset {ENV} to train eagerly")
    return tuple(names)


def compiles(cfg: Any) -> bool:
    """Whether a fit of `cfg` (a `LearnConfig`) takes compiled training steps in this process."""
    from methods.learning import distributed

    return cfg.network is None and cfg.model in compiled_networks() and not distributed.current().distributed


def compile_network(net: Any, dynamic: bool | None = None) -> Any:
    """`net` (a torch module) compiled for training steps; it shares `net`'s parameters and
    buffers. `dynamic`: torch.compile's (None: static shapes until a batch of other shapes)."""
    import torch

    return torch.compile(net, backend=BACKEND, dynamic=dynamic, options={"fallback_random": True})


def kernel_record() -> dict | None:
    """What `provenance.float_kernels` records of compiled steps: the networks, the backend and
    the vector instruction set inductor generates code for; None when no network is compiled."""
    names = compiled_networks()
    if not names:
        return None
    from torch._inductor.cpu_vec_isa import pick_vec_isa

    return {"networks": list(names), "backend": BACKEND, "vec_isa": str(pick_vec_isa()) or "none"}
