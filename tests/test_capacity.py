"""Capacity of the learned units: parameter counts and forward FLOPs (torch's FlopCounterMode)."""
from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from methods.learning.capacity import capacity_record, forward_flops, parameter_count  # noqa: E402
from methods.learning.config import resolve_config  # noqa: E402
from methods.learning.data import prepare, vertex_target  # noqa: E402
from methods.learning.network import build_model  # noqa: E402
from methods.registry import create_method  # noqa: E402
from tests.meshes import bumpy_sphere  # noqa: E402

KINDS = {"schellingformer": ("schellingformer", "bce"), "pointnet2": ("pointnet2", "bce"), "dgcnn": ("dgcnn", "bce")}


class _Linear(torch.nn.Module):
    """A per-point linear layer on a batch's positions: 2 x in x out FLOPs per point."""

    def __init__(self) -> None:
        super().__init__()
        self.layer = torch.nn.Linear(3, 5)
        self.frozen = torch.nn.Parameter(torch.zeros(7), requires_grad=False)

    def forward(self, batch):
        return self.layer(batch["x"][:, :3])


def _item(cfg, sample):
    target = vertex_target(cfg, sample.mesh, sample.gt_points, sample.gt_heatmap)
    return prepare(cfg, sample.mesh, target_vertex=target)


def test_the_counts_of_a_linear_layer():
    cfg = resolve_config("pointnet2", "bce", "tiny")
    sample = bumpy_sphere(0)
    item = _item(cfg, sample)
    net = _Linear()
    assert parameter_count(net) == 3 * 5 + 5  # the frozen parameter does not count
    n = int(item["pos"].shape[0])
    assert forward_flops(cfg, net, item, torch.device("cpu")) == 2 * 3 * 5 * n


@pytest.mark.parametrize("name", list(KINDS))
def test_every_network_is_counted_the_same_way_twice_without_changing(name):
    cfg = resolve_config(*KINDS[name], "tiny")
    items = [_item(cfg, bumpy_sphere(i)) for i in range(2)]
    net = build_model(cfg)
    net.train()
    before = {k: v.clone() for k, v in net.state_dict().items()}
    first = capacity_record(cfg, net, items, torch.device("cpu"))
    assert first == capacity_record(cfg, net, items, torch.device("cpu"))
    assert first["parameters"] == sum(p.numel() for p in net.parameters()) and first["forward_flops"] > 0
    assert first["flops_points"] == max(int(it["pos"].shape[0]) for it in items)
    assert net.training  # the mode is restored, and the BatchNorm statistics are untouched
    assert all(torch.equal(before[k], v) for k, v in net.state_dict().items())


def test_width_scales_the_capacity_and_training_records_it(tmp_path):
    narrow = create_method("schellingformer-bce", profile="tiny", width=0.5)
    wide = create_method("schellingformer-bce", profile="tiny", width=2.0)
    samples = [bumpy_sphere(i) for i in range(3)]
    counts = []
    for method in (narrow, wide):
        method.fit(samples, seed=0)
        counts.append(method.training_summary["capacity"])
    assert counts[0]["parameters"] < counts[1]["parameters"]
    assert counts[0]["forward_flops"] < counts[1]["forward_flops"]
