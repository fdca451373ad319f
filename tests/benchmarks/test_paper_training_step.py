"""One training step of each learned network at the `paper` profile: 16,384 input points of a
bumpy icosphere of 81,920 faces (batch 1; forward, backward and SGD; on CUDA when there is a GPU,
else on two torch threads), with
the dense FLOPs of the step (torch's FlopCounterMode: matrix products only, no gathers, norms or
softmax) recorded beside the time. These are the per-step costs the study-grid estimate of
docs/cluster.md starts from (`make benchmarks`)."""
from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from geometry.mesh import Mesh  # noqa: E402
from methods.learning.config import resolve_config  # noqa: E402
from methods.learning.data import make_batch, prepare, to_device, vertex_target  # noqa: E402
from methods.learning.network import build_model, compute_loss  # noqa: E402
from shapes.poor_meshes import bumpy_sphere  # noqa: E402

MODELS = {"schellingformer": ("schellingformer", "region"), "pointnet2": ("pointnet2", "bce"),
          "dgcnn": ("dgcnn", "bce")}


def paper_step(name: str):
    """(step function, dense FLOPs of one step) of `name` at the paper profile."""
    cfg = resolve_config(*MODELS[name], "paper", progress=False)
    vertices, faces, axes = bumpy_sphere(6, seed=0)
    mesh = Mesh(vertices, faces, name="bumpy-81920")
    gt = np.unique(np.argmax((vertices / np.linalg.norm(vertices, axis=1, keepdims=True)) @ axes.T, axis=0))
    item = prepare(cfg, mesh, target_vertex=vertex_target(cfg, mesh, gt, None))
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device.type == "cuda":
        item = to_device(item, device)
    torch.manual_seed(0)
    net = build_model(cfg).to(device).train()
    optimiser = torch.optim.SGD(net.parameters(), lr=1e-4, momentum=0.9)
    rng = np.random.default_rng(0)

    def step():
        batch = make_batch(cfg, [item], device, rng)
        loss = compute_loss(cfg, net(batch), batch)
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        optimiser.step()
        if device.type == "cuda":
            torch.cuda.synchronize()

    from torch.utils.flop_counter import FlopCounterMode

    counter = FlopCounterMode(display=False)
    with counter:
        step()
    return step, counter.get_total_flops()


@pytest.mark.benchmark
@pytest.mark.parametrize("name", list(MODELS))
def test_paper_training_step(benchmark, name):
    torch.set_num_threads(2)
    benchmark.group = f"paper-step-16384-{'cuda' if torch.cuda.is_available() else 'cpu'}"
    step, flops = paper_step(name)
    benchmark.extra_info["dense_gflop"] = flops / 1e9
    benchmark.pedantic(step, rounds=3)
