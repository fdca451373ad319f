"""One validation round of a learned unit (its tuned F1 on the tuning split, the checkpoint
rule's number) as the trainer runs it ("now": one eval forward per mesh gives its loss and its
map, scored through the kept `bench.validation_views`) against the implementation it replaced
("before", rebuilt here as the reference: a batched loss pass, a second forward per mesh for
the map, and a per-process LRU cache of whole evaluators). Both in one group, so
`make benchmarks` shows their ratio; both give the same F1 (asserted).

Setup: 8 tuning meshes (bumpy spheres, four of 10,242 and four of 2,562 vertices), PointNet++
at the quick profile (1,024 points, one torch thread), a memory budget that holds the solvers
of half the meshes (the real-size case: 57 tuning meshes, about 2.5 GiB of solvers, a 1.5 GiB
budget). Every round first moves the weights a little (as 100 training steps do), so the maps
drift; a first, cold round precedes the measured ones.
"""
from __future__ import annotations

from collections import OrderedDict

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from bench.mesh_evaluator import EvalParams, MeshEvaluator  # noqa: E402
from bench.runner import TunedF1Score  # noqa: E402
from bench.validation_views import BATCHED_FACTOR_BYTES_PER_VERTEX, reset_views  # noqa: E402
from geometry.mesh import Mesh  # noqa: E402
from methods.learning import loop  # noqa: E402
from methods.learning.config import resolve_config  # noqa: E402
from methods.learning.data import prepare_samples  # noqa: E402
from methods.learning.network import build_model, predict_prepared  # noqa: E402
from metrics.tuning import choose_extraction  # noqa: E402
from shapes.poor_meshes import bumpy_sphere  # noqa: E402
from shapes.sample import Sample  # noqa: E402

LEVELS = (5, 5, 5, 5, 4, 4, 4, 4)  # icosphere levels of the tuning meshes


def tuning_meshes() -> list[Sample]:
    samples = []
    for seed, level in enumerate(LEVELS):
        vertices, faces, axes = bumpy_sphere(level, seed=seed)
        gt = np.unique(np.argmax((vertices / np.linalg.norm(vertices, axis=1, keepdims=True)) @ axes.T, axis=0))
        samples.append(Sample(mesh_id=f"bumpy-{seed}", category="bumpy", mesh=Mesh(vertices, faces), gt_points=gt))
    return samples


def half_the_solvers(samples: list[Sample]) -> int:
    return BATCHED_FACTOR_BYTES_PER_VERTEX * sum(s.mesh.n_vertices for s in samples) // 2


class LruEvaluators:
    """The cache validation used before: whole evaluators, least recently used out past a budget."""

    def __init__(self, budget: int) -> None:
        self.budget, self.kept = budget, OrderedDict()

    def __call__(self, sample: Sample, params: EvalParams) -> MeshEvaluator:
        hit = self.kept.get(sample.mesh_id)
        if hit is not None:
            self.kept.move_to_end(sample.mesh_id)
            return hit
        hit = self.kept[sample.mesh_id] = MeshEvaluator(sample, params)
        while len(self.kept) > 1 and sum(self._bytes(e) for e in self.kept.values()) > self.budget:
            self.kept.popitem(last=False)
        return hit

    @staticmethod
    def _bytes(evaluator: MeshEvaluator) -> int:
        return (evaluator.solver.nbytes + evaluator.gt_fields_nbytes
                + BATCHED_FACTOR_BYTES_PER_VERTEX * evaluator.sample.mesh.n_vertices)


def round_before(cfg, net, samples, items, params, evaluators: LruEvaluators) -> tuple[float, float]:
    """(val loss, tuned F1) as the trainer computed them before the views."""
    val_loss = loop.mean_loss(cfg, net, items, torch.device("cpu"))
    maps = [predict_prepared(cfg, net, s.mesh, it, torch.device("cpu")) for s, it in zip(samples, items, strict=True)]
    grids = [evaluators(s, params).grid_f1(np.asarray(m, np.float32).astype(np.float64))
             for s, m in zip(samples, maps, strict=True)]
    return val_loss, choose_extraction(f1_per_mesh=grids).tuned_f1


def round_now(cfg, net, samples, items, params, score: TunedF1Score) -> tuple[float, float]:
    return loop._validation_f1(cfg, net, samples, items, torch.device("cpu"), score)


def drifting(net: torch.nn.Module, seed: int):
    """A closure that moves every weight by 1% of its spread, seeded, per call."""
    generator = torch.Generator().manual_seed(seed)

    @torch.no_grad()
    def move() -> None:
        for p in net.parameters():
            p.add_(0.01 * (p.std() if p.numel() > 1 else p.abs()) * torch.randn(p.shape, generator=generator))

    return move


@pytest.fixture(scope="module")
def setup():
    samples = tuning_meshes()
    cfg = resolve_config("pointnet2", "bce", "quick", progress=False)
    items = prepare_samples(cfg, samples, "")
    return cfg, samples, items, EvalParams(), {}


@pytest.mark.benchmark
@pytest.mark.parametrize("implementation", ["before", "now"])
def test_validation_round(benchmark, setup, implementation):
    cfg, samples, items, params, f1s = setup
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        torch.manual_seed(0)
        net = build_model(cfg).eval()
        move = drifting(net, 1)
        budget = half_the_solvers(samples)
        if implementation == "before":
            evaluators = LruEvaluators(budget)

            def validate():
                move()
                return round_before(cfg, net, samples, items, params, evaluators)
        else:
            reset_views(resident_bytes=budget)
            score = TunedF1Score(samples, params)

            def validate():
                move()
                return round_now(cfg, net, samples, items, params, score)

        seen = [validate()]  # the cold first round
        benchmark.group = "validation-round"

        def measured():
            seen.append(validate())

        benchmark.pedantic(measured, rounds=3)
        f1s[implementation] = [f1 for _, f1 in seen]
        if len(f1s) == 2:  # the same weights round after round: the same numbers
            assert f1s["before"] == f1s["now"]
    finally:
        torch.set_num_threads(previous)
        reset_views()
