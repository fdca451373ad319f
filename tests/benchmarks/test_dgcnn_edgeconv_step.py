"""One DGCNN training step (forward, backward, SGD with momentum; one torch thread) with each
EdgeConv implementation: "pointwise" (the default, no (N, k, C) edge tensors) and "per_edge"
(the edge tensors through the MLP). Two sizes as the suite trains them: 1,024 points per mesh
at the `quick` profile (batch 4, width 0.5, embedding 256) and 16,384 points at the `paper`
profile (batch 1, width 1, embedding 1024). Both implementations of a size are in one group,
so `make benchmarks` shows their ratio."""
from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from geometry.mesh import Mesh  # noqa: E402
from methods.learning.config import resolve_config  # noqa: E402
from methods.learning.data import make_batch, prepare, vertex_target  # noqa: E402
from methods.learning.dgcnn import EdgeConv  # noqa: E402
from methods.learning.network import build_model, compute_loss  # noqa: E402
from shapes.poor_meshes import bumpy_sphere  # noqa: E402

SIZES = {1024: ("quick", 4, 4), 16384: ("paper", 1, 6)}  # points: profile, batch, icosphere level


def prepared_batch(n_points: int):
    """(config, prepared items) of `n_points` per mesh at that size's profile and batch."""
    profile, batch, level = SIZES[n_points]
    cfg = resolve_config("dgcnn", "bce", profile, progress=False, max_points=n_points, batch_size=batch)
    items = []
    for seed in range(batch):
        vertices, faces, axes = bumpy_sphere(level, seed=seed)
        mesh = Mesh(vertices, faces, name=f"bumpy-{seed}")
        gt = np.unique(np.argmax((vertices / np.linalg.norm(vertices, axis=1, keepdims=True)) @ axes.T, axis=0))
        items.append(prepare(cfg, mesh, target_vertex=vertex_target(cfg, mesh, gt, None)))
    return cfg, items


def training_step(cfg, items, implementation: str):
    """A closure running one optimizer step of a fresh (seeded) DGCNN with that EdgeConv."""
    torch.manual_seed(0)
    net = build_model(cfg).train()
    for module in net.modules():
        if isinstance(module, EdgeConv):
            module.implementation = implementation
    optimiser = torch.optim.SGD(net.parameters(), lr=1e-4, momentum=0.9)
    rng = np.random.default_rng(0)

    def step():
        batch = make_batch(cfg, items, torch.device("cpu"), rng)
        loss = compute_loss(cfg, net(batch), batch)
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        optimiser.step()

    return step


@pytest.fixture(scope="module")
def prepared():
    return {}


@pytest.mark.benchmark
@pytest.mark.parametrize("implementation", EdgeConv.IMPLEMENTATIONS)
@pytest.mark.parametrize("n_points", list(SIZES))
def test_dgcnn_edgeconv_step(benchmark, prepared, n_points, implementation):
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        if n_points not in prepared:
            prepared[n_points] = prepared_batch(n_points)
        benchmark.group = f"dgcnn-edgeconv-step-{n_points}"
        step = training_step(*prepared[n_points], implementation)
        step()  # warm-up
        benchmark.pedantic(step, rounds=5 if n_points <= 1024 else 3)
    finally:
        torch.set_num_threads(previous)
