"""Learned methods (methods.learning): layers, ops, losses, trainer, method wrappers.

Everything runs the `tiny` profile on small icospheres, single-threaded, in seconds.
"""
from __future__ import annotations

import csv
import subprocess
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from methods.learning import features as feats  # noqa: E402
from methods.learning import ops  # noqa: E402
from methods.learning.config import CALIBRATED, LOSSES, MODELS, PROFILES, resolve_config  # noqa: E402
from methods.learning.data import make_batch, prepare, vertex_target  # noqa: E402
from methods.learning.losses import per_point_bce, region_aware_loss  # noqa: E402
from methods.learning.network import build_model, compute_loss  # noqa: E402
from methods.registry import REGISTRY, create_method, method_class  # noqa: E402
from shapes.sample import Sample  # noqa: E402
from tests.meshes import bumpy_sphere  # noqa: E402

LEARNED = ("schellingformer", "pointnet2", "dgcnn", "pointnet2-sphm", "dgcnn-sphm")
KINDS = {"schellingformer": ("schellingformer", "region"), "pointnet2": ("pointnet2", "bce"),
         "dgcnn": ("dgcnn", "bce"), "pointnet2-sphm": ("pointnet2", "region"), "dgcnn-sphm": ("dgcnn", "region")}


pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(scope="module")
def samples() -> list[Sample]:
    return [bumpy_sphere(i) for i in range(4)]


def _batch(name: str, sample: Sample, n: int = 2, augment: bool = True, **overrides):
    cfg = resolve_config(*KINDS[name], "tiny", **overrides)
    target = vertex_target(cfg, sample.mesh, sample.gt_points, sample.gt_heatmap)
    item = prepare(cfg, sample.mesh, target_vertex=target, fps_start=3)
    rng = np.random.default_rng(0) if augment else None
    return cfg, make_batch(cfg, [item] * n, torch.device("cpu"), rng)


# ----------------------------------------------------------------------------- ops


def test_knn_matches_brute_force():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(300, 3))
    queries = rng.normal(size=(50, 3))
    brute = np.argsort(((queries[:, None] - pts[None]) ** 2).sum(-1), axis=1, kind="stable")[:, :7]
    assert np.array_equal(ops.knn(pts, 7, queries).numpy(), brute)
    chunked = ops.knn_chunked(torch.from_numpy(pts), 7, torch.from_numpy(queries), chunk=16).numpy()
    assert np.array_equal(chunked, brute)
    self_knn = ops.knn(pts, 5).numpy()
    assert np.array_equal(self_knn[:, 0], np.arange(300))
    # fewer points than k: padded by repeating the farthest found
    small = ops.knn_numpy(pts[:3], 5)[1]
    assert small.shape == (3, 5) and np.all(small[:, 3:] == small[:, 2:3])
    feat = torch.from_numpy(rng.normal(size=(120, 16)))
    dense = torch.cdist(feat, feat).argsort(1)[:, :4]
    assert torch.equal(ops.knn_chunked(feat, 4, chunk=25), dense)


def test_exhaustive_knn_matches_the_blocked_one():
    rng = np.random.default_rng(2)
    feat = torch.from_numpy(np.maximum(rng.normal(size=(700, 64)), 0).astype(np.float32))
    fast, blocked = ops.knn_exhaustive(feat, 20), ops.knn_chunked(feat, 20, chunk=128)
    assert fast.dtype == torch.int64 and fast.shape == (700, 20)
    assert torch.equal(fast.sort(1).values, blocked.sort(1).values)
    assert torch.equal(fast[:, 0], torch.arange(700))
    small = ops.knn_exhaustive(feat[:3], 5)  # fewer points than k: padded like knn_numpy
    assert small.shape == (3, 5) and bool((small[:, 3:] == small[:, 2:3]).all()) and int(small.max()) < 3
    as_double = feat.double()
    assert torch.equal(ops.knn_exhaustive(as_double, 6), ops.knn_chunked(as_double, 6))


def test_fps_matches_brute_force():
    rng = np.random.default_rng(1)
    pts = rng.random((200, 3))
    start = 17
    idx = ops.farthest_point_sample(pts, 20, start=start).numpy()
    expected = [start]
    for _ in range(19):
        d = np.min(((pts[:, None] - pts[expected][None]) ** 2).sum(-1), axis=1)
        expected.append(int(np.argmax(d)))
    assert idx.tolist() == expected
    torch_idx = ops.farthest_point_sample(torch.from_numpy(pts), 20, start=start)
    assert torch_idx.tolist() == expected
    assert len(set(ops.farthest_point_sample(pts, 500).tolist())) == 200  # clipped to N


def test_three_nn_interpolation():
    rng = np.random.default_rng(2)
    src = rng.random((40, 3))
    dst = np.concatenate([src[:5], rng.random((10, 3))])
    idx, w = ops.three_nn_weights(src, dst)
    assert idx.shape == (15, 3) and np.allclose(w.sum(1), 1.0)
    values = torch.from_numpy(rng.random((40, 2)).astype(np.float32))
    out = ops.interpolate(values, torch.from_numpy(idx), torch.from_numpy(w))
    assert torch.allclose(out[:5], values[:5], atol=1e-4)  # coincident points reproduce their value


def test_level_plan_shapes_and_collate():
    rng = np.random.default_rng(3)
    plans = [ops.build_level_plan(rng.random((n, 3)), strides=(1, 4, 4), nsample=(8, 8, 8), laplacian=True)
             for n in (100, 37)]
    sizes = [[len(lv["orig"]) for lv in plan] for plan in plans]
    assert sizes == [[100, 25, 7], [37, 10, 4]]
    for plan in plans:
        for level, lv in enumerate(plan):
            assert lv["nbr"].shape == (len(lv["orig"]), 8) and lv["lap"].shape == lv["nbr"].shape
            if level:
                assert lv["down"].max() < len(plan[level - 1]["orig"])
                assert lv["up_idx"].shape == (len(plan[level - 1]["orig"]), 3)
    levels, offsets = ops.collate_plans(plans)
    assert offsets[0] == [100, 137] and offsets[2] == [7, 11]
    assert int(levels[1]["nbr"][25:].min()) >= 25 and int(levels[1]["down"][25:].min()) >= 100
    assert int(levels[2]["up_idx"][25:].min()) >= 7


def test_laplacian_affinity_matches_protocol_formula():
    """L_ij = exp(-|p_i - p_j|^2 / sigma^2), L~_ij = L_ij / (sum_{k != i} L_ik + delta),
    sigma = mean kNN distance, L~_ii = 1 (docs/protocol.md section 6; eps in the denominator)."""
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 2, 0], [0, 0, 3.5], [1.2, 0.9, 0.4]], dtype=np.float64)
    k = 3
    plan = ops.build_level_plan(pts, strides=(1,), nsample=(k,), laplacian=True)
    nbr, lap = plan[0]["nbr"], plan[0]["lap"]
    d2 = ((pts[:, None] - pts[None]) ** 2).sum(-1)
    order = np.argsort(d2, axis=1, kind="stable")[:, :k]
    assert np.array_equal(nbr, order)
    off = np.sqrt(np.take_along_axis(d2, order, 1)[:, 1:])
    sigma = off.mean()
    raw = np.exp(-off ** 2 / (sigma ** 2 + 1e-12))
    expected = np.concatenate([np.ones((5, 1)), raw / (raw.sum(1, keepdims=True) + 1e-8)], 1)
    assert np.allclose(lap, expected, atol=1e-6)
    # by hand for point 0: neighbours 1 (d^2 = 1) and 4 (d^2 = 2.41)
    assert nbr[0].tolist() == [0, 1, 4]
    a, b = np.exp(-1.0 / sigma ** 2), np.exp(-2.41 / sigma ** 2)
    assert lap[0, 1:].tolist() == pytest.approx([a / (a + b), b / (a + b)], rel=1e-5)


# ----------------------------------------------------------------------------- features and losses


def test_features_switch_and_squash(samples):
    mesh = samples[0].mesh
    for name, width in (("xyz", 0), ("xyz+gauss", 1), ("xyz+gauss+gaussdiff", 2)):
        pos, extra = feats.face_tokens(mesh, name)
        assert pos.shape == (mesh.n_faces, 3) and extra.shape == (mesh.n_faces, width)
        assert np.isfinite(extra).all()
        assert np.linalg.norm(feats.normalise_points(mesh, mesh.vertices), axis=1).max() == pytest.approx(1.0)
    heavy = np.array([0.0, 1e-3, -2e-3, 5.0])
    for mode in feats.SQUASH:
        assert np.isfinite(feats.squash(heavy, mode)).all()
    assert np.all(np.sign(feats.squash(heavy, "log1p")) == np.sign(heavy))
    target = feats.face_targets(mesh, np.arange(mesh.n_vertices, dtype=float))
    assert target[0] == pytest.approx(mesh.faces[0].mean())
    binary = feats.binary_vertex_targets(mesh, np.array([0]), dilate=1)
    assert binary[0] == 1 and binary.sum() == 1 + 5  # icosphere vertex 0 has valence 5
    with pytest.raises(ValueError):
        feats.n_curvature_channels("xyz+normals")


def test_region_aware_loss_matches_hand_computation():
    pred = torch.tensor([0.5, 0.2, 0.0, 0.1])
    target = torch.tensor([1.0, 0.01, 0.015, 0.5])
    # T > 0.015: indices 0 and 3 (0.015 itself is background)
    hand_sum = 0.9 * ((0.5 - 1.0) ** 2 + (0.1 - 0.5) ** 2) + 0.1 * ((0.2 - 0.01) ** 2 + (0.0 - 0.015) ** 2)
    assert float(region_aware_loss(pred, target, reduction="sum")) == pytest.approx(hand_sum, rel=1e-6)
    assert float(region_aware_loss(pred, target)) == pytest.approx(hand_sum, rel=1e-6)  # the paper's sum
    assert float(region_aware_loss(pred, target, reduction="mean")) == pytest.approx(hand_sum / 4, rel=1e-6)
    # two meshes in a batch: mean of per-mesh means
    two = region_aware_loss(pred, target, offsets=[1, 4], reduction="mean")
    first = 0.9 * 0.25
    second = (0.9 * 0.16 + 0.1 * (0.19 ** 2 + 0.015 ** 2)) / 3
    assert float(two) == pytest.approx((first + second) / 2, rel=1e-6)
    logits = torch.tensor([0.0, 0.0])
    bce = per_point_bce(logits, torch.tensor([1.0, 0.0]), pos_weight=10.0)
    assert float(bce) == pytest.approx((10 * np.log(2) + np.log(2)) / 2, rel=1e-6)


# ----------------------------------------------------------------------------- models


@pytest.mark.parametrize("name", LEARNED)
def test_every_layer_shapes_finite_and_gradients(name, samples):
    cfg, batch = _batch(name, samples[0])
    torch.manual_seed(0)
    model = build_model(cfg)
    bad = []

    def hook(module, args, output):
        if torch.is_tensor(output) and not torch.isfinite(output).all():
            bad.append(type(module).__name__)

    handles = [m.register_forward_hook(hook) for m in model.modules()]
    model.train()
    out = model(batch)
    for h in handles:
        h.remove()
    n0 = batch["levels"][0]["orig"].shape[0]
    assert out.shape == (n0,) and not bad
    loss = compute_loss(cfg, out, batch)
    loss.backward()
    for pname, param in model.named_parameters():
        assert param.grad is not None, f"{name}: no gradient reaches {pname}"
        assert torch.isfinite(param.grad).all(), pname
        if param.ndim > 1:  # a bias right before a BN legitimately gets ~0
            assert float(param.grad.abs().sum()) > 0, f"{name}: zero gradient at {pname}"


def test_schellingformer_stage_shapes(samples):
    cfg, batch = _batch("schellingformer", samples[0], n=2)
    model = build_model(cfg)
    model.eval()
    shapes = []
    for level, td in enumerate(model.down):
        td.register_forward_hook(lambda m, a, o, level=level: shapes.append((level, tuple(o.shape))))
    model(batch)
    sizes = [sum(len(p) for p in [batch["levels"][level]["orig"]]) for level in range(5)]
    assert shapes == [(level, (sizes[level], cfg.planes[level])) for level in range(5)]
    assert sizes == [2 * 192, 2 * 48, 2 * 12, 2 * 4, 2 * 4]  # floor of 4 points per level


def test_laplacian_switch(samples):
    cfg_on, batch = _batch("schellingformer", samples[0], augment=False)
    on = build_model(cfg_on)
    off = build_model(resolve_config("schellingformer", "region", "tiny", laplacian=False))
    attn_on = next(m for m in on.modules() if type(m).__name__ == "LaplacianVectorAttention")
    attn_off = next(m for m in off.modules() if type(m).__name__ == "LaplacianVectorAttention")
    assert attn_on.w_mlp[0].in_features == attn_off.w_mlp[0].in_features + 1
    on.eval()
    with torch.no_grad():
        ref = on(batch)
        for lv in batch["levels"]:
            lv["lap"] = torch.rand_like(lv["lap"])
        assert not torch.allclose(ref, on(batch))  # L~ really steers the attention
    off_plan = prepare(resolve_config("schellingformer", "region", "tiny", laplacian=False), samples[0].mesh)
    assert "lap" not in off_plan["plan"][0]


def test_dgcnn_feature_knn_is_within_each_mesh():
    from methods.learning.dgcnn import dynamic_knn

    x = torch.cat([torch.zeros(30, 4), torch.zeros(20, 4)])  # identical features across meshes
    idx = dynamic_knn(x, 5, [30, 50], chunk=7)
    assert int(idx[:30].max()) < 30 and int(idx[30:].min()) >= 30


def test_dgcnn_per_point_products_equal_the_per_edge_definition():
    """EdgeConv's first Linear per point and the head's global part per mesh are rewrites of
    MLP(cat(x_j - x_i, x_i)) and Linear(cat(g, local)): same numbers up to float rounding."""
    from methods.learning.dgcnn import DGCNNNet, dynamic_knn
    from methods.learning.ops import gather, segment_expand, segment_max

    torch.manual_seed(0)
    net = DGCNNNet(5, k=6, emb=32, width=0.25).eval()
    x = torch.randn(90, 5)
    offsets = [40, 90]
    nbr = torch.cat([ops.knn_chunked(x[:40, :3], 6), ops.knn_chunked(x[40:, :3], 6) + 40])

    def edge_conv(layer, feat, idx):
        centre = feat.unsqueeze(1).expand(-1, idx.shape[1], -1)
        return layer.mlp(torch.cat([gather(feat, idx) - centre, centre], -1)).max(1).values

    with torch.no_grad():
        x1 = edge_conv(net.ec1, x, nbr)
        x2 = edge_conv(net.ec2, x1, dynamic_knn(x1, 6, offsets))
        x3 = edge_conv(net.ec3, x2, dynamic_knn(x2, 6, offsets))
        local = torch.cat([x1, x2, x3], -1)
        g = segment_expand(segment_max(net.emb(local), offsets), offsets)
        expected = net.head(torch.cat([g, local], -1)).squeeze(-1)
        got = net({"x": x, "levels": [{"nbr": nbr}], "offsets": [offsets]})
    assert torch.allclose(got, expected, rtol=1e-5, atol=1e-5)


# ----------------------------------------------------------------------------- trainer and methods


def test_registry_entries_and_config():
    for name in LEARNED:
        spec = REGISTRY[name]
        assert spec.learned
        cls = method_class(name)
        assert cls.name == name and cls.needs_training
    method = create_method("schellingformer", profile="tiny", features="xyz", laplacian=False, epochs=3)
    cfg = method.config()
    assert cfg["profile"] == "tiny" and cfg["features"] == "xyz" and cfg["laplacian"] is False
    assert cfg["epochs"] == 3 and cfg["method"] == "schellingformer" and cfg["lr"] == CALIBRATED["region"]["lr"]
    assert create_method("pointnet2-sphm", profile="quick").config()["loss"] == "region"
    assert create_method("dgcnn", profile="paper").config()["dgcnn_k"] == 20
    with pytest.raises(TypeError):
        create_method("dgcnn", profile="tiny", not_a_field=1)
    with pytest.raises(ValueError):
        create_method("dgcnn", profile="huge")


def test_no_torch_at_import():
    code = ("import sys, methods.registry, methods.learning; "
            "sys.exit(1 if 'torch' in sys.modules else 0)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


@pytest.mark.parametrize("name", ["schellingformer", "pointnet2", "dgcnn-sphm"])
def test_fit_predict_large_mesh_maps_back(name, samples, tmp_path):
    method = create_method(name, profile="tiny", epochs=1)
    method.fit(samples[:2], seed=0, workdir=tmp_path)
    big = bumpy_sphere(9, subdivisions=4).mesh  # 2562 vertices, 5120 faces > max_points
    pred = method.predict(big)
    assert pred.shape == (big.n_vertices,) and pred.dtype == np.float64 and np.isfinite(pred).all()
    assert pred.min() == 0.0 and pred.max() == 1.0
    assert (tmp_path / "last.pt").exists() and (tmp_path / "best.pt").exists()


def test_bce_targets_survive_subsampling():
    sample = bumpy_sphere(5, subdivisions=4)
    cfg = resolve_config("pointnet2", "bce", "tiny")
    target = vertex_target(cfg, sample.mesh, sample.gt_points, None)
    item = prepare(cfg, sample.mesh, target_vertex=target, fps_start=0)
    assert len(item["target"]) == cfg.max_points
    assert item["target"].sum() >= len(sample.gt_points)  # every GT vertex marks a kept point


@pytest.mark.slow
def test_tiny_model_overfits_one_mesh():
    sample = bumpy_sphere(0)  # 320 faces, all kept (max_points 512)
    method = create_method("schellingformer", profile="tiny", epochs=60, augment=False, batch_size=1,
                           max_points=512, strides=(1, 2, 2, 2, 2), lr_milestones=(0.8, 0.9))
    method.fit([sample], seed=0)
    losses = [e["train_loss"] for e in method.training_summary["rounds"]]
    assert losses[-1] < losses[0] / 20, losses  # the training loss falls by more than 20x
    pred = method.predict(sample.mesh)
    truth = vertex_target(method._cfg, sample.mesh, sample.gt_points, None)
    assert np.corrcoef(pred, truth)[0, 1] > 0.5


def test_save_load_round_trip(samples, tmp_path):
    for name in ("schellingformer", "dgcnn"):
        method = create_method(name, profile="tiny")
        method.fit(samples, seed=0)
        method.save(tmp_path / f"{name}.pt")
        loaded = method_class(name).load(tmp_path / f"{name}.pt")
        assert loaded.config() == {**method.config(), "device": "auto"}
        for s in samples[:2]:
            assert np.array_equal(method.predict(s.mesh), loaded.predict(s.mesh))


def test_same_seed_same_predictions(samples):
    runs = []
    for seed in (0, 0, 1):
        method = create_method("pointnet2-sphm", profile="tiny")
        method.fit(samples, seed=seed)
        runs.append(method.predict(samples[0].mesh))
    assert np.array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


def test_resume_continues_with_more_epochs(samples, tmp_path):
    first = create_method("schellingformer", profile="tiny", epochs=2)
    first.fit(samples, seed=0, workdir=tmp_path)
    assert first.training_summary["stop_reason"] == "budget" and first.training_summary["steps"] == 4
    # a fresh object (a new process) with more epochs on the same workdir continues at epoch 2
    # (4 meshes, batch 2: two steps per epoch, one validation round per epoch)
    second = create_method("schellingformer", profile="tiny", epochs=4)
    second.fit(samples, seed=0, workdir=tmp_path)
    assert second.training_summary["resumed_from_step"] == 4
    assert [e["step"] for e in second.training_summary["rounds"]] == [6, 8]
    with open(tmp_path / "train_log.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["step"]) for r in rows] == [2, 4, 6, 8]
    assert [float(r["epoch"]) for r in rows] == [1, 2, 3, 4]
    assert tuple(rows[0]) == ("step", "epoch", "train_loss", "val_loss", "val_f1", "lr", "seconds", "val_seconds",
                              "grad_norm_median", "grad_norm_max", "clipped_steps")
    assert all(0 <= float(r["val_seconds"]) <= float(r["seconds"]) for r in rows)
    ck = torch.load(tmp_path / "last.pt", weights_only=True)
    assert ck["state"]["step"] == 8 and ck["config"]["epochs"] == 4 and "optimizer" in ck
    # a different config refuses the workdir instead of mixing runs
    with pytest.raises(ValueError):
        create_method("schellingformer", profile="tiny", epochs=4, lr=0.01).fit(samples, seed=0, workdir=tmp_path)


def test_resume_after_kill_equals_uninterrupted_run(samples, tmp_path, monkeypatch):
    from methods.learning import loop

    real_save = loop.atomic_save

    def killed_in_epoch_3(obj, path):
        if path.name == "last.pt" and obj["state"]["step"] == 6:
            raise KeyboardInterrupt("simulated kill")
        real_save(obj, path)

    monkeypatch.setattr(loop, "atomic_save", killed_in_epoch_3)
    with pytest.raises(KeyboardInterrupt):
        create_method("dgcnn-sphm", profile="tiny", epochs=4).fit(samples, seed=0, workdir=tmp_path / "killed")
    monkeypatch.setattr(loop, "atomic_save", real_save)
    resumed = create_method("dgcnn-sphm", profile="tiny", epochs=4)
    resumed.fit(samples, seed=0, workdir=tmp_path / "killed")
    assert resumed.training_summary["resumed_from_step"] == 4
    with open(tmp_path / "killed" / "train_log.csv") as fh:
        assert [int(r["step"]) for r in csv.DictReader(fh)] == [2, 4, 6, 8]  # epoch 3 logged once
    with open(tmp_path / "killed" / "step_log.csv") as fh:
        assert [int(r["step"]) for r in csv.DictReader(fh)] == list(range(1, 9))  # every step once
    straight = create_method("dgcnn-sphm", profile="tiny", epochs=4)
    straight.fit(samples, seed=0, workdir=tmp_path / "straight")
    assert np.array_equal(resumed.predict(samples[1].mesh), straight.predict(samples[1].mesh))
    # a finished run is not retrained: fit again only loads the best checkpoint
    again = create_method("dgcnn-sphm", profile="tiny", epochs=4)
    again.fit(samples, seed=0, workdir=tmp_path / "straight")
    assert "rounds" not in again.training_summary
    assert np.array_equal(again.predict(samples[1].mesh), straight.predict(samples[1].mesh))


def test_validation_split_and_best_checkpoint(samples, tmp_path):
    method = create_method("dgcnn-sphm", profile="tiny", epochs=3, val_fraction=0.25)
    method.fit(samples, seed=0, workdir=tmp_path)
    summary = method.training_summary
    assert summary["n_train"] == 3 and summary["n_val"] == 1
    best = torch.load(tmp_path / "best.pt", weights_only=True)
    vals = [e["val_loss"] for e in summary["rounds"]]
    assert best["step"] == summary["rounds"][int(np.argmin(vals))]["step"] and best["config"]["profile"] == "tiny"
    explicit = create_method("dgcnn-sphm", profile="tiny", epochs=1)
    explicit.fit(samples[:3], seed=0, validation=samples[3:])
    assert explicit.training_summary["n_val"] == 1


# ----------------------------------------------------------------------------- fixed bugs and the budget


def test_small_levels_pad_without_counting_neighbours_twice():
    """A level with fewer points than k: padding columns get no attention weight and no L~."""
    from methods.learning.schellingformer import LaplacianVectorAttention

    rng = np.random.default_rng(4)
    points = rng.random((6, 3))
    padded = ops.build_level_plan(points, strides=(1,), nsample=(8,), laplacian=True)[0]
    exact = ops.build_level_plan(points, strides=(1,), nsample=(6,), laplacian=True)[0]
    assert padded["mask"].sum(1).tolist() == [6] * 6 and exact["mask"].all()
    assert np.allclose(padded["lap"][:, :6], exact["lap"]) and not padded["lap"][:, 6:].any()
    assert np.all(padded["lap"][:, 1:].sum(1) <= 1.0 + 1e-6)  # row-normalised, as the formula says
    layer = LaplacianVectorAttention(8, share_planes=4).eval()
    p = torch.from_numpy(points.astype(np.float32))
    x = torch.from_numpy(rng.random((6, 8)).astype(np.float32))
    t = lambda a: torch.from_numpy(np.ascontiguousarray(a))  # noqa: E731
    with torch.no_grad():
        a = layer(p, x, t(padded["nbr"]), t(padded["lap"]), t(padded["mask"]))
        b = layer(p, x, t(exact["nbr"]), t(exact["lap"]), t(exact["mask"]))
    assert torch.allclose(a, b, atol=1e-6)


def test_dgcnn_embedding_width_is_taken_as_given():
    cfg = resolve_config("dgcnn", "bce", "quick")
    assert cfg.dgcnn_emb == 256 and cfg.width == 0.5
    assert build_model(cfg).emb[0].out_features == 256
    assert build_model(resolve_config("dgcnn", "bce", "paper")).emb[0].out_features == 1024


def test_interpolation_powers_follow_each_reference():
    source = np.array([[0.0, 0, 0], [2.0, 0, 0], [0, 4.0, 0], [9.0, 9, 9]])
    target = np.array([[0.5, 0, 0]])  # distances 0.5, 1.5, ~4.03
    d = np.linalg.norm(source[:3] - target, axis=1)
    for power in (1.0, 2.0):
        idx, w = ops.three_nn_weights(source, target, power=power)
        expected = (1 / d ** power) / (1 / d ** power).sum()
        assert idx[0].tolist() == [0, 1, 2] and np.allclose(w[0], expected, rtol=1e-5)
    idx, w = ops.three_nn_weights(source[:2], target)  # two sources: no weight counted twice
    assert np.allclose(w[0], [0.75, 0.25, 0.0], rtol=1e-5)
    from methods.learning.data import level_plan

    rng = np.random.default_rng(5)
    pts = rng.random((64, 3))
    plan = level_plan(resolve_config("pointnet2", "bce", "tiny"), pts, 0)
    lv = plan[1]
    dist = np.linalg.norm(pts[lv["orig"]][lv["up_idx"]] - pts[:, None, :], axis=2)
    inv = 1 / (dist ** 2 + 1e-8)
    assert np.allclose(lv["up_w"], inv / inv.sum(1, keepdims=True), rtol=1e-4)


def test_plateau_schedule_drops_twice_then_stops():
    from methods.learning.schedule import LoopState, Schedule

    cfg = resolve_config("pointnet2", "bce", "quick", patience=2, max_steps=10_000, eval_every=10,
                         lr_schedule="plateau")
    schedule = Schedule.for_config(cfg, batches_per_epoch=7)
    assert schedule.total_steps == 10_000 and schedule.eval_every == 10
    state, lrs = LoopState(), []
    for i, metric in enumerate([0.1, 0.2, 0.2, 0.2, 0.3, 0.301, 0.302, 0.302, 0.302]):
        state.step = 10 * (i + 1)
        schedule.observe(cfg, state, metric, relative=False)
        lrs.append(schedule.lr(cfg, state, state.step))
        if state.stop_reason:
            break
    # 0.2 twice without improvement -> first drop; 0.301 and 0.302 are within plateau_delta of 0.3
    assert lrs[:4] == pytest.approx([cfg.lr, cfg.lr, cfg.lr, cfg.lr * cfg.lr_gamma])
    assert state.lr_drops == 2 and state.stop_reason == "plateau" and state.best_step == 70
    # the quick profile: the paper's drops over the step budget, no early stop (it could not fire)
    quick = resolve_config("pointnet2", "bce", "quick")
    s = Schedule.for_config(quick, batches_per_epoch=72)
    assert (s.total_steps, s.milestones, quick.early_stop) == (1500, (900, 1200), False)
    with pytest.raises(ValueError, match="early_stop can never fire: 3 validation"):
        resolve_config("pointnet2", "bce", "quick", early_stop=True)
    longer = resolve_config("pointnet2", "bce", "quick", max_steps=3000, early_stop=True)  # drops at 1800, 2400
    s2, state = Schedule.for_config(longer, batches_per_epoch=72), LoopState()
    for i in range(30):  # no improvement after the first validation
        state.step = 100 * (i + 1)
        s2.observe(longer, state, 0.5 if i == 0 else 0.4, relative=False)
        if state.stop_reason:
            break
    # 3 flat validations of rounds trained wholly at the final lr (2400-2800) before the stop
    assert (state.stop_reason, state.step, state.best_step, state.lr_drops) == ("plateau", 2800, 100, 2)
    budget = resolve_config("pointnet2", "bce", "paper")  # the paper: x0.1 at 60% and 80% of 80 epochs
    s = Schedule.for_config(budget, batches_per_epoch=10)
    assert s.total_steps == 800 and s.milestones == (480, 640)
    assert [s.lr(budget, LoopState(), k) for k in (479, 480, 640)] == pytest.approx([0.05, 0.005, 0.0005])


def test_checkpoint_is_chosen_on_the_validation_score(samples, tmp_path):
    scores = iter([0.2, 0.6, 0.4, 0.5])
    seen = []

    def val_score(maps):
        seen.append([m.shape for m in maps])
        return next(scores)

    method = create_method("pointnet2", profile="tiny", epochs=4, bn_recalibrate=False)
    method.fit(samples[:3], seed=0, validation=samples[3:], workdir=tmp_path, val_score=val_score)
    summary = method.training_summary
    assert seen[0] == [(samples[3].mesh.n_vertices,)]  # full-mesh saliency of each validation mesh
    assert summary["best_step"] == 4 and summary["best_metric"] == 0.6  # 2 batches per epoch
    assert torch.load(tmp_path / "best.pt", weights_only=True)["step"] == 4
    with open(tmp_path / "train_log.csv") as fh:
        assert [float(r["val_f1"]) for r in csv.DictReader(fh)] == [0.2, 0.6, 0.4, 0.5]


def test_paper_profile_is_the_paper_recipe():
    cfg = resolve_config("schellingformer", "region", "paper")
    assert (cfg.loss_reduction, cfg.loss_scale, cfg.tau, cfg.lam) == ("sum", 1.0, 0.015, 0.1)
    assert (cfg.lr, cfg.momentum, cfg.weight_decay, cfg.epochs, cfg.lr_milestones) == (0.05, 0.9, 1e-4, 80, (0.6, 0.8))
    assert (cfg.aug_rotation, cfg.aug_scale, cfg.aug_jitter) == ("none", (0.9, 1.1), 0.0)
    assert sum(p.numel() for p in build_model(cfg).parameters()) == 7_766_277
    quick = resolve_config("schellingformer", "region", "quick")
    assert all(b >= 2 for b in quick.blocks)  # attention at every encoder stage
    assert {k: getattr(quick, k) for k in CALIBRATED["region"]} == CALIBRATED["region"]
    bce = resolve_config("dgcnn", "bce", "quick")
    assert {k: getattr(bce, k) for k in CALIBRATED["bce"]} == CALIBRATED["bce"]
    assert resolve_config("dgcnn", "bce", "quick", pos_weight=7.0).pos_weight == 7.0  # options win
    every = {resolve_config(m, loss, p).grad_clip for m in MODELS for loss in LOSSES for p in PROFILES}
    assert every == {2.0}  # one gradient clip for every network, loss and profile


def test_ablation_options_of_the_learned_comparison(samples):
    """The equal-budget ablations are recorded options, not silent changes of a method."""
    bce = create_method("schellingformer[loss=bce,token_normals=on]", profile="tiny")
    cfg = bce.config()
    assert (cfg["model"], cfg["loss"], cfg["token_normals"]) == ("schellingformer", "bce", True)
    _, batch = _batch("dgcnn", samples[0], use_normals=True)  # reference: vertex normals rotate
    cfg_sf = resolve_config("schellingformer", "bce", "tiny", token_normals=True, aug_rotation="so3")
    item = prepare(cfg_sf, samples[0].mesh,
                   target_vertex=vertex_target(cfg_sf, samples[0].mesh, samples[0].gt_points, None))
    batch = make_batch(cfg_sf, [item], torch.device("cpu"), np.random.default_rng(0))
    assert batch["x"].shape[1] == 3 + 2 + 3  # xyz, G, Gdiff, unit face normal
    assert np.allclose(batch["extra"][:, 2:].norm(dim=1).numpy(), 1.0, atol=1e-5)  # rotated, still unit
    from methods.learning.network import schellingformer_planes

    quick = resolve_config("schellingformer", "region", "quick")
    assert schellingformer_planes(quick) == (16, 32, 64, 128, 256)
    assert schellingformer_planes(resolve_config("schellingformer", "region", "quick", width=1.0)) == (
        32, 64, 128, 256, 512)
    assert sum(p.numel() for p in build_model(quick).parameters()) == 1_223_145
    plain = create_method("dgcnn[use_normals=off]", profile="tiny").config()
    assert plain["use_normals"] is False


@pytest.mark.parametrize("name", ["schellingformer", "dgcnn"])
def test_device_resident_batches_equal_host_batches(name, samples):
    """The accelerator path (items moved once, collated and augmented on the device) builds
    the same batch as the host path, checked here with the CPU as the device."""
    from methods.learning.data import to_device

    cfg = resolve_config(*KINDS[name], "tiny", aug_rotation="so3", aug_jitter=0.01, token_normals=True)
    items = [prepare(cfg, s.mesh, target_vertex=vertex_target(cfg, s.mesh, s.gt_points, None)) for s in samples[:3]]
    host = make_batch(cfg, items, torch.device("cpu"), np.random.default_rng(7))
    dev = make_batch(cfg, [to_device(it, torch.device("cpu")) for it in items], torch.device("cpu"),
                     np.random.default_rng(7))
    assert host["offsets"] == dev["offsets"]
    assert torch.allclose(host["x"], dev["x"], atol=1e-5) and torch.equal(host["target"], dev["target"])
    for a, b in zip(host["levels"], dev["levels"], strict=True):
        assert a.keys() == b.keys()
        for key in a:
            assert torch.allclose(a[key].double(), b[key].double(), atol=1e-5), key


def test_damaged_checkpoint_is_named_and_training_restarts(samples, tmp_path):
    first = create_method("pointnet2", profile="tiny", epochs=2)
    first.fit(samples, seed=0, workdir=tmp_path)
    last = tmp_path / "last.pt"
    last.write_bytes(last.read_bytes()[:300])
    again = create_method("pointnet2", profile="tiny", epochs=2)
    with pytest.warns(UserWarning, match=r"last\.pt: damaged checkpoint"):
        again.fit(samples, seed=0, workdir=tmp_path)
    assert again.training_summary["resumed_from_step"] == 0 and again.training_summary["steps"] == 4
    fresh = create_method("pointnet2", profile="tiny", epochs=2)
    fresh.fit(samples, seed=0, workdir=tmp_path / "fresh")
    for mesh in samples[:2]:
        np.testing.assert_array_equal(again.predict(mesh.mesh), fresh.predict(mesh.mesh))


def test_heat_source_points_ignores_a_shipped_map_and_moves_tau_to_the_suite_map():
    """heat_source="dataset" trains on the map a sample ships (thresholded by tau as is);
    "points" builds the suite's map from the GT points and moves tau to its width."""
    from methods.learning.data import sample_region_threshold, shipped_heatmap
    from methods.learning.losses import region_tau

    mesh = bumpy_sphere(0).mesh
    shipped = np.linspace(0.0, 1.0, mesh.n_vertices)
    sample = Sample(mesh_id="s", category="c", mesh=mesh, gt_points=np.array([0, 5]), gt_heatmap=shipped)
    dataset_cfg = resolve_config("schellingformer", "region", "quick")
    points_cfg = resolve_config("schellingformer", "region", "quick", heat_source="points")
    assert np.array_equal(shipped_heatmap(dataset_cfg, sample), shipped)
    assert shipped_heatmap(points_cfg, sample) is None
    assert np.array_equal(vertex_target(dataset_cfg, mesh, sample.gt_points, shipped_heatmap(dataset_cfg, sample)),
                          shipped)
    built = vertex_target(points_cfg, mesh, sample.gt_points, shipped_heatmap(points_cfg, sample))
    assert built[sample.gt_points].min() == 1.0 and not np.array_equal(built, shipped)
    assert sample_region_threshold(dataset_cfg, sample) == dataset_cfg.tau
    assert sample_region_threshold(points_cfg, sample) == region_tau(points_cfg.tau, points_cfg.heat_sigma_factor,
                                                                      points_cfg.tau_reference_sigma)
    with pytest.raises(ValueError, match="heat_source"):
        resolve_config("schellingformer", "region", "quick", heat_source="clicks")


def test_tensorboard_curves_match_the_training_log_and_resume_without_doubling(samples, tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    create_method("dgcnn-sphm", profile="tiny", epochs=2, tensorboard=True).fit(samples, seed=0, workdir=tmp_path)
    # a resume with more epochs (tensorboard is a runtime option: the workdir stays compatible)
    create_method("dgcnn-sphm", profile="tiny", epochs=4, tensorboard=True).fit(samples, seed=0, workdir=tmp_path)
    with open(tmp_path / "train_log.csv") as fh:
        rows = list(csv.DictReader(fh))
    events = EventAccumulator(str(tmp_path / "tensorboard"))
    events.Reload()
    logged = events.Tags()["scalars"]
    for key in ("train_loss", "val_loss", "val_f1", "lr"):
        if all(r[key] in ("", "nan") for r in rows):  # no validation set here: nothing to draw
            assert f"dgcnn-sphm/{key}" not in logged
            continue
        scalars = events.Scalars(f"dgcnn-sphm/{key}")
        assert [s.step for s in scalars] == [int(r["step"]) for r in rows] == [2, 4, 6, 8]
        np.testing.assert_allclose([s.value for s in scalars], [float(r[key]) for r in rows], rtol=1e-6)


def test_a_log_of_fewer_columns_is_resumed_with_the_new_ones(tmp_path):
    from methods.learning.checkpoints import LOG_FIELDS, append_log, truncate_log

    log = tmp_path / "train_log.csv"
    log.write_text("step,epoch,train_loss,val_loss,val_f1,lr,seconds\n2,1,0.5,0.4,,0.1,3\n4,2,0.4,0.3,,0.1,3\n")
    truncate_log(log, 2)
    append_log(log, {"step": 4, "epoch": 2, "train_loss": 0.3, "val_loss": 0.2, "val_f1": 0.5, "lr": 0.1,
                     "seconds": 3.0, "val_seconds": 1.0, "grad_norm_median": 3.0, "grad_norm_max": 5.0,
                     "clipped_steps": 2})
    with log.open() as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == LOG_FIELDS and [len(r) for r in rows] == [len(LOG_FIELDS)] * 3
    assert rows[1][0] == "2" and rows[1][-1] == "" and rows[2][-1] == "2"


@pytest.mark.parametrize("name", ["pointnet2", "schellingformer"])
def test_every_step_logs_its_gradient_norm_before_the_clip(samples, tmp_path, name):
    """step_log.csv: one row per step, the pre-clip global norm and whether the clip shortened it;
    train_log's round columns and run.json's clipped share follow from it."""
    method = create_method(name, profile="tiny", epochs=3, grad_clip=0.5)
    method.fit(samples, seed=0, workdir=tmp_path)
    with open(tmp_path / "step_log.csv") as fh:
        steps = list(csv.DictReader(fh))
    with open(tmp_path / "train_log.csv") as fh:
        rounds = list(csv.DictReader(fh))
    norms = np.array([float(r["grad_norm"]) for r in steps])
    assert [int(r["step"]) for r in steps] == list(range(1, 7)) and (norms > 0).all()
    assert [int(r["clipped"]) for r in steps] == [int(n > 0.5) for n in norms]
    np.testing.assert_allclose(norms[:3], method.training_summary["first_grad_norms"], rtol=1e-5)
    per_round = norms.reshape(3, 2)
    np.testing.assert_allclose([float(r["grad_norm_median"]) for r in rounds], np.median(per_round, 1), rtol=1e-5)
    np.testing.assert_allclose([float(r["grad_norm_max"]) for r in rounds], per_round.max(1), rtol=1e-5)
    assert [int(r["clipped_steps"]) for r in rounds] == [int((row > 0.5).sum()) for row in per_round]
    gradients = method.training_summary["gradients"]
    assert gradients["steps"] == 6 and gradients["clipped_steps"] == int((norms > 0.5).sum())
    assert gradients["clipped_share"] == pytest.approx(gradients["clipped_steps"] / 6)


def test_no_clip_logs_the_norm_and_never_a_clipped_step(samples, tmp_path):
    method = create_method("pointnet2", profile="tiny", epochs=1, grad_clip=None)
    method.fit(samples, seed=0, workdir=tmp_path)
    with open(tmp_path / "step_log.csv") as fh:
        assert [r["clipped"] for r in csv.DictReader(fh)] == ["0", "0"]
    assert method.training_summary["gradients"]["clipped_share"] == 0.0


def test_adamw_is_an_optimizer_option(samples, tmp_path):
    """optimizer=adamw: AdamW with decoupled weight decay; its step does not grow with the loss's scale."""
    from methods.learning.loop import make_optimizer
    from methods.learning.network import build_model

    method = create_method("dgcnn", profile="tiny", epochs=2, optimizer="adamw", lr=1e-3)
    net = build_model(method._cfg)
    optimizer = make_optimizer(method._cfg, net)
    assert isinstance(optimizer, torch.optim.AdamW) and optimizer.defaults["weight_decay"] == 1e-4
    method.fit(samples, seed=0, workdir=tmp_path)
    assert np.isfinite(method.predict(samples[0].mesh)).all()
    with pytest.raises(ValueError, match="unknown optimizer 'adam'"):
        create_method("dgcnn", profile="tiny", optimizer="adam")
    # the first AdamW update moves each weight by about lr, whatever the loss's scale
    moved = []
    for scale in (1.0, 1000.0):
        torch.manual_seed(0)
        layer = torch.nn.Linear(4, 1)
        before = layer.weight.detach().clone()
        cfg = create_method("dgcnn", profile="tiny", optimizer="adamw", lr=1e-3, weight_decay=0.0)._cfg
        opt = make_optimizer(cfg, layer)
        (scale * layer(torch.ones(2, 4)).sum()).backward()
        opt.step()
        moved.append((layer.weight.detach() - before).abs())
    torch.testing.assert_close(moved[0], moved[1], rtol=1e-4, atol=1e-8)


def test_trainings_that_differ_only_in_the_optimizer_or_loss_weights_share_prepared_meshes(samples):
    """`prepare_samples` reuses a list this process prepared for a config that differs only in
    fields it never reads; the reused list equals a fresh preparation, and a field it reads
    (the BCE dilation, the heat map's width) prepares afresh."""
    from methods.learning import data as data_module

    base = resolve_config("pointnet2", "bce", "tiny")
    # a summed loss resolves without the calibration, so the one prepared field it sets is pinned
    other = resolve_config("pointnet2", "bce", "tiny", lr=0.3, optimizer="sgd", loss_scale=7.0,
                           loss_reduction="sum", pos_weight=30.0, max_steps=9, eval_every=3, seed=5, grad_clip=None,
                           bce_dilate=base.bce_dilate)
    assert data_module.prepared_key(base, samples) == data_module.prepared_key(other, samples)
    assert data_module.prepared_key(base, samples) != data_module.prepared_key(
        resolve_config("pointnet2", "bce", "tiny", bce_dilate=base.bce_dilate + 1), samples)
    region = resolve_config("pointnet2", "region", "tiny")
    assert data_module.prepared_key(region, samples) != data_module.prepared_key(
        resolve_config("pointnet2", "region", "tiny", heat_sigma_factor=0.01), samples)
    assert data_module.prepared_key(region, samples) != data_module.prepared_key(
        resolve_config("pointnet2", "region", "tiny", tau_reference_sigma=None), samples)
    data_module._PREPARED.clear()
    first = data_module.prepare_samples(base, samples)
    reused = data_module.prepare_samples(other, samples)
    assert all(a is b for a, b in zip(first, reused, strict=True))
    data_module._PREPARED.clear()
    fresh = data_module.prepare_samples(other, samples)
    for a, b in zip(reused, fresh, strict=True):
        assert a.keys() == b.keys()
        for key in ("pos", "extra", "nn_full", "up_idx", "up_w", "target"):
            assert np.array_equal(a[key], b[key])
        for la, lb in zip(a["plan"], b["plan"], strict=True):
            assert la.keys() == lb.keys() and all(np.array_equal(la[k], lb[k]) for k in la)
    for field_name in data_module.NOT_PREPARED_FIELDS:  # every exempt field is one prepare never reads
        assert field_name in {f for f in base.to_dict()}, field_name
