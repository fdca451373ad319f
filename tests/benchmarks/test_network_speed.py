"""One paper-scale DGCNN training step (batch 1, forward + backward + SGD) at 2,048 and
16,384 points, with the exact feature-space kNN through faiss (the default) and through the
blocked torch top-k it replaced: read the ratio from one run (`make benchmarks`)."""
from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from methods.learning import dgcnn  # noqa: E402
from methods.learning.ops import knn, knn_chunked  # noqa: E402


def _step(n: int, blocked: bool):
    torch.manual_seed(0)
    points = torch.rand(n, 3)
    batch = {"x": torch.cat([points, torch.randn(n, 6)], 1), "levels": [{"nbr": knn(points, 20)}],
             "offsets": [[n]]}
    net = dgcnn.DGCNNNet(9)
    optimiser = torch.optim.SGD(net.parameters(), lr=1e-3)
    target = torch.rand(n)

    def step():
        optimiser.zero_grad()
        loss = ((net(batch) - target) ** 2).mean()
        loss.backward()
        optimiser.step()

    if blocked:
        original = dgcnn.knn_exhaustive

        def run():
            dgcnn.knn_exhaustive = lambda x, k: knn_chunked(x, k)
            try:
                step()
            finally:
                dgcnn.knn_exhaustive = original
        return run
    return step


@pytest.mark.benchmark
@pytest.mark.parametrize("knn_kind", ["faiss", "blocked-topk"])
@pytest.mark.parametrize("n", [2048, 16384])
def test_dgcnn_paper_step(benchmark, n, knn_kind):
    torch.set_num_threads(2)
    benchmark.group = f"dgcnn-step-{n}"
    step = _step(n, blocked=knn_kind == "blocked-topk")
    step()  # warm-up
    benchmark.pedantic(step, rounds=3)
