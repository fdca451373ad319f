"""One training protocol for every network: what the trainer and the predictor do, checked
against a hand computation on tiny inputs (each of these failed on the trainer before it)."""
from __future__ import annotations

import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from scipy.spatial import cKDTree  # noqa: E402

from methods.learning.config import resolve_config  # noqa: E402
from methods.learning.data import make_batch, prepare, prepare_samples, tokens, vertex_target  # noqa: E402
from methods.learning.layers import BN  # noqa: E402
from methods.learning.losses import region_aware_loss, region_tau  # noqa: E402
from methods.learning.network import compute_loss, predict_prepared  # noqa: E402
from methods.learning.schellingformer import LaplacianVectorAttention  # noqa: E402
from methods.registry import REGISTRY, create_method  # noqa: E402
from tests.meshes import bumpy_sphere  # noqa: E402


@pytest.fixture(scope="module")
def samples():
    return [bumpy_sphere(i) for i in range(4)]


def test_batch_statistics_count_only_real_neighbours():
    """A level of 4 points with k = 8 neighbour columns: 4 of them repeat the last real one."""
    torch.manual_seed(0)
    attention = LaplacianVectorAttention(8, share_planes=4, laplacian=False).train()
    p, x = torch.randn(4, 3), torch.randn(4, 8)
    real = torch.tensor([[0, 1, 2, 3]] * 4)
    nbr = torch.cat([real, real[:, -1:].repeat(1, 4)], 1)
    mask = torch.arange(8).expand(4, 8) < 4
    attention(p, x, nbr, None, mask)
    linear, bn = attention.pos[0], attention.pos[1]
    rel = (p.unsqueeze(1) - p[real]).reshape(-1, 3)  # the 16 real rows only
    expected = bn.momentum * linear(rel).detach().mean(0)
    assert torch.allclose(bn.running_mean, expected, atol=1e-6)


def test_masked_batch_norm_normalises_with_the_real_rows():
    bn = BN(2).train()
    rows = torch.tensor([[1.0, 2.0], [3.0, 6.0], [3.0, 6.0], [3.0, 6.0]])
    mask = torch.tensor([True, True, False, False])
    out = bn(rows, mask)
    assert torch.allclose(out[:2], torch.tensor([[-1.0, -1.0], [1.0, 1.0]]), atol=1e-4)  # mean 2/4, sd 1/2
    assert torch.allclose(out[2:], out[1:2].expand(2, 2))  # repeats normalised with the same statistics


class _CoordinateNet(torch.nn.Module):
    """Outputs the x coordinate of every input point (so interpolation can be checked by hand)."""

    def __init__(self):
        super().__init__()
        self.dummy = torch.nn.Parameter(torch.zeros(1))

    def forward(self, batch):
        return batch["x"][:, 0] + 0 * self.dummy


def test_predictions_reach_every_vertex_by_three_nn_interpolation(samples):
    cfg = resolve_config("dgcnn", "region", "tiny", max_points=64)
    mesh = samples[0].mesh
    item = prepare(cfg, mesh)
    got = predict_prepared(cfg, _CoordinateNet(), mesh, item, torch.device("cpu"))
    positions = tokens(cfg, mesh)[0]  # (V, 3) the network's frame; item["pos"] are the 64 kept ones
    kept = item["pos"].astype(np.float64)
    nearest = cKDTree(kept).query(positions, k=3)[0]
    idx = item["up_idx"]  # the 3 nearest kept points (checked by distance: ties may swap which)
    dist = np.linalg.norm(positions[:, None, :] - kept[idx], axis=2)
    assert np.allclose(np.sort(dist, 1), nearest, atol=1e-6)
    weights = 1.0 / (dist + 1e-8)  # DGCNN has no upsampling of its own: Point Transformer's 1/d
    expected = (kept[idx, 0] * weights).sum(1) / weights.sum(1)
    expected = (expected - expected.min()) / (expected.max() - expected.min())
    assert np.allclose(got, expected, atol=1e-4)
    assert len(np.unique(np.round(got, 6))) > 64  # not a copy of the kept values


def test_non_finite_outputs_are_an_error_naming_the_mesh(samples):
    class Broken(_CoordinateNet):
        def forward(self, batch):
            out = super().forward(batch).clone()
            out[0] = float("nan")
            return out

    cfg = resolve_config("dgcnn", "region", "tiny")
    mesh = samples[1].mesh
    with pytest.raises(FloatingPointError, match="bumpy1"):
        predict_prepared(cfg, Broken(), mesh, prepare(cfg, mesh), torch.device("cpu"))


def test_the_scored_checkpoint_is_the_deployed_model(samples):
    """With precise BN the maps a validation scored are exactly what the kept model predicts."""
    seen = []

    def val_score(maps):
        seen.append([m.copy() for m in maps])
        return [0.1, 0.9, 0.3, 0.2][len(seen) - 1]

    method = create_method("pointnet2", profile="tiny", epochs=4, bn_recalibrate=True)
    method.fit(samples[:3], seed=0, validation=samples[3:], val_score=val_score)
    assert method.training_summary["best_step"] == 4  # the second validation (2 batches per epoch)
    assert np.array_equal(method.predict(samples[3].mesh), seen[1][0])


def test_region_threshold_marks_the_region_of_the_paper_maps():
    """tau = 0.015 on Chen's maps (sigma 0.01 sqrt(area)) and the moved tau on a map three times
    wider mark the same geodesic disc; tau itself would mark one three times wider."""
    moved = region_tau(0.015, 0.03, 0.01)
    assert moved == pytest.approx(0.015 ** (1 / 9))
    radius = lambda tau, s: s * math.sqrt(2 * math.log(1 / tau))  # noqa: E731  exp(-r^2 / 2 s^2) = tau
    assert radius(moved, 0.03) == pytest.approx(radius(0.015, 0.01))
    assert radius(0.015, 0.03) == pytest.approx(3 * radius(0.015, 0.01))
    assert region_tau(0.015, None, 0.01) == 0.015 and region_tau(0.015, 0.03, None) == 0.015


def test_region_loss_uses_each_meshes_threshold(samples):
    cfg = resolve_config("schellingformer", "region", "tiny")
    items = prepare_samples(cfg, samples[:2])
    tau = region_tau(cfg.tau, cfg.heat_sigma_factor, cfg.tau_reference_sigma)
    for item in items:
        assert np.array_equal(item["in_region"], item["target"] > tau)
    pred, target = torch.zeros(5), torch.tensor([0.0, 0.1, 0.5, 0.7, 1.0])
    inside = target > tau
    by_mask = region_aware_loss(pred, target, lam=0.1, reduction="sum", in_region=inside)
    assert float(by_mask) == pytest.approx(0.1 * (0.01 + 0.25) + 0.9 * (0.49 + 1.0))
    batch = make_batch(cfg, items, torch.device("cpu"))
    out = torch.zeros_like(batch["target"])
    assert float(compute_loss(cfg, out, batch)) == pytest.approx(float(region_aware_loss(
        out, batch["target"], lam=cfg.lam, reduction=cfg.loss_reduction, offsets=batch["offsets"][0],
        in_region=batch["target"] > tau)) * cfg.loss_scale, rel=1e-6)


def test_every_learned_method_has_a_like_for_like_partner():
    """Each loss has a SchellingFormer and the three baselines, each network both losses."""
    learned = {(spec.architecture, spec.loss) for spec in REGISTRY.values() if spec.learned and spec.in_all}
    assert learned == {(a, loss) for a in ("schellingformer", "pointnet2", "dgcnn", "meshcnn")
                       for loss in ("region", "bce")}
    for name, spec in REGISTRY.items():
        if spec.learned:
            cfg = create_method(name, profile="tiny").config()
            assert (cfg["model"], cfg["loss"]) == (spec.architecture, spec.loss)


def test_bce_targets_are_dilated_as_configured(samples):
    sample = samples[0]
    for dilate in (0, 1):
        cfg = resolve_config("pointnet2", "bce", "tiny", bce_dilate=dilate)
        target = vertex_target(cfg, sample.mesh, sample.gt_points, None)
        assert (target.sum() == len(sample.gt_points)) == (dilate == 0)
