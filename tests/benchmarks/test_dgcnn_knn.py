"""DGCNN's feature-space kNN: KD-tree (the CPU path) against blocked distances + topk (the
earlier CPU path, still the accelerator path), and one paper-profile training step at 2,048 and
16,384 points (batch 1, two torch threads, forward + backward + SGD step) with each
(run with `make benchmarks`; read the ratio from one run).
"""
from __future__ import annotations

import numpy as np
import pytest
import torch

import methods.learning.dgcnn as dgcnn
from methods.learning.config import resolve_config, torch_threads
from methods.learning.data import make_batch, prepare_samples
from methods.learning.network import build_model, compute_loss
from methods.learning.ops import knn_chunked
from shapes.poor_meshes import needle_scan


def _chunked_dynamic_knn(x, k, offsets, chunk=1024):
    starts = [0, *offsets[:-1]]
    return torch.cat([knn_chunked(x[s:e].detach(), k, chunk=chunk) + s for s, e in zip(starts, offsets)], 0)


@pytest.fixture(scope="module", params=[2048, 16384])
def prepared(request):
    cfg = resolve_config("dgcnn", "bce", "paper", max_points=request.param)
    sample = needle_scan(subdivisions=5)  # 17k vertices, so 16,384 FPS points exist
    return cfg, prepare_samples(cfg, [sample], "")


def _step(cfg, items):
    with torch_threads(2):
        torch.manual_seed(0)
        model = build_model(cfg)
        optimizer = torch.optim.SGD(model.parameters(), lr=0.01, momentum=0.9)
        batch = make_batch(cfg, items, torch.device("cpu"), np.random.default_rng(0))
        loss = compute_loss(cfg, model(batch), batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        return float(loss)


@pytest.mark.benchmark
@pytest.mark.parametrize("knn", ["kdtree", "blocked-topk"])
def test_dgcnn_paper_step(benchmark, prepared, knn, monkeypatch):
    cfg, items = prepared
    benchmark.group = f"dgcnn-step-{cfg.max_points}"
    if knn == "blocked-topk":
        monkeypatch.setattr(dgcnn, "dynamic_knn", _chunked_dynamic_knn)
    loss = benchmark.pedantic(_step, args=(cfg, items), rounds=3, warmup_rounds=1)
    assert np.isfinite(loss)
