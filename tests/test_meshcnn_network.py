"""MeshCNN's network (methods.learning.meshcnn) under the shared trainer: MeshConv's symmetry, the
equivariance to vertex and face order, the invariance to rigid motion, pooling and unpooling, a
small overfit, the trainer's fit and resume, and the poor meshes."""
from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from geometry.mesh import Mesh  # noqa: E402
from methods.checks import permuted  # noqa: E402
from methods.learning.config import resolve_config  # noqa: E402
from methods.learning.data import make_batch, prepare  # noqa: E402
from methods.learning.meshcnn import EdgeLevel, MeshConv, pool, pool_features, unpool_features  # noqa: E402
from methods.learning.meshcnn_mesh import MeshCNNInputError, edge_topology  # noqa: E402
from methods.learning.network import build_model, compute_loss, saliency_from_output  # noqa: E402
from methods.registry import create_method  # noqa: E402
from shapes.sample import Sample  # noqa: E402
from tests.meshes import icosphere, noisy_ellipsoid  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_thread")
CPU = torch.device("cpu")
ROTATION = np.array([[0.36, 0.48, -0.8], [-0.8, 0.6, 0.0], [0.48, 0.64, 0.6]])  # orthonormal, det 1


def tiny_config(loss: str = "bce", **overrides):
    return resolve_config("meshcnn", loss, "tiny", **overrides)


def eval_map(cfg, net, mesh: Mesh) -> np.ndarray:
    item = prepare(cfg, mesh)
    with torch.no_grad():
        return saliency_from_output(cfg, mesh, item, net.eval()(make_batch(cfg, [item], CPU)))


def test_meshconv_is_invariant_to_the_two_orderings_only():
    topology = edge_topology(noisy_ellipsoid(2, seed=4).faces)
    torch.manual_seed(0)
    conv = MeshConv(3, 4)
    x = torch.randn(topology.n_edges, 3, dtype=torch.float64)
    conv = conv.double()

    def run(gemm):
        level = EdgeLevel.of([topology], CPU)
        level.gemm = torch.from_numpy(gemm)
        return conv(x, level)

    base = run(topology.gemm)
    torch.testing.assert_close(run(topology.gemm[:, [2, 3, 0, 1]]), base)  # (c, d, a, b)
    assert (run(topology.gemm[:, [1, 0, 3, 2]]) - base).abs().max() > 1e-3  # (b, a, d, c) is another input


def test_pool_then_unpool_restores_the_edge_count_and_group_means():
    topology = edge_topology(icosphere(3).faces)
    level = EdgeLevel.of([topology, topology], CPU)
    x = torch.randn(level.n_edges, 6, dtype=torch.float64)
    pooled = pool(x, level, [600, 900])
    assert [t.n_edges for t in pooled.level.topologies] == [600, 900]
    coarse = pool_features(x, pooled)
    assert coarse.shape == (1500, 6)
    restored = unpool_features(coarse, pooled, level.n_edges)
    assert restored.shape == x.shape
    ones = torch.ones(level.n_edges, 1, dtype=torch.float64)
    torch.testing.assert_close(unpool_features(pool_features(ones, pooled), pooled, level.n_edges), ones)
    # an edge alone in its group keeps its own feature through pool and unpool
    rows, cols = pooled.rows.numpy(), pooled.cols.numpy()
    alone = [c for r, c in zip(rows, cols, strict=True) if np.sum(rows == r) == 1 and np.sum(cols == c) == 1]
    assert alone
    torch.testing.assert_close(restored[alone], x[alone])


@pytest.mark.parametrize("subdivisions", [2, 3])  # within the tiny budget (480 edges > 300: simplified) and above
def test_permuting_vertices_and_faces_permutes_the_map(subdivisions):
    cfg = tiny_config()
    torch.manual_seed(0)
    net = build_model(cfg)
    mesh = noisy_ellipsoid(subdivisions, seed=5)
    moved, order = permuted(mesh, seed=3)
    expected = eval_map(cfg, net, mesh)[order]
    np.testing.assert_allclose(eval_map(cfg, net, moved), expected, atol=1e-5)
    assert np.ptp(expected) > 0.5  # a real map, not a constant


def test_the_map_is_invariant_to_rigid_motion_and_scaling():
    cfg = tiny_config("region")
    torch.manual_seed(1)
    net = build_model(cfg)
    mesh = noisy_ellipsoid(3, seed=6)
    moved = Mesh(3.1 * mesh.vertices @ ROTATION.T + np.array([2.0, -4.0, 1.0]), mesh.faces, name=mesh.name)
    np.testing.assert_allclose(eval_map(cfg, net, moved), eval_map(cfg, net, mesh), atol=1e-5)


def test_a_small_mesh_is_overfit():
    """Adam on two 162-vertex meshes: the BCE loss falls by a large factor within 200 steps."""
    cfg = tiny_config("bce", loss_scale=1.0)
    meshes = [noisy_ellipsoid(2, seed=7), noisy_ellipsoid(2, seed=8)]
    items = []
    for k, mesh in enumerate(meshes):
        target = np.zeros(mesh.n_vertices)
        target[[5 + k, 60, 120 - k]] = 1.0
        items.append(prepare(cfg, mesh, target_vertex=target))
    torch.manual_seed(0)
    net = build_model(cfg).train()
    optimizer = torch.optim.Adam(net.parameters(), lr=3e-3)
    batch = make_batch(cfg, items, CPU)
    losses = []
    for _ in range(200):
        loss = compute_loss(cfg, net(batch), batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(float(loss.detach()))
    assert losses[-1] < losses[0] / 20


def test_the_shared_trainer_fits_resumes_and_predicts(tmp_path):
    mesh = icosphere(2)
    train = [Sample(f"s{i}", "sphere", noisy_ellipsoid(2, seed=10 + i), np.array([i, 40 + i])) for i in range(3)]
    method = create_method("meshcnn-sphm", profile="tiny", device="cpu", aug_rotation="so3", aug_jitter=0.005)
    method.fit(train, seed=0, workdir=tmp_path)
    steps = method.training_summary["steps"]
    assert steps > 0 and method.training_summary["capacity"]["parameters"] > 0
    again = create_method("meshcnn-sphm", profile="tiny", device="cpu", aug_rotation="so3", aug_jitter=0.005)
    again.fit(train, seed=0, workdir=tmp_path)
    assert again.training_summary["resumed_from_step"] == steps
    saliency = again.predict(mesh)
    assert saliency.shape == (mesh.n_vertices,) and np.isfinite(saliency).all()
    np.testing.assert_array_equal(saliency, method.predict(mesh))


def with_hole() -> Mesh:
    mesh = noisy_ellipsoid(3, seed=11)
    return Mesh(mesh.vertices, mesh.faces[8:], name="with-hole")


def with_fin() -> Mesh:
    mesh = noisy_ellipsoid(3, seed=12)
    a, b = mesh.edges[10]
    return Mesh(np.vstack([mesh.vertices, [[2.0, 2.0, 2.0]]]), np.vstack([mesh.faces, [[a, b, mesh.n_vertices]]]),
                name="non-manifold-edge")


def two_components() -> Mesh:
    first, second = noisy_ellipsoid(3, seed=13), noisy_ellipsoid(2, seed=14)
    vertices = np.vstack([first.vertices, second.vertices + np.array([4.0, 0.0, 0.0])])
    return Mesh(vertices, np.vstack([first.faces, second.faces + first.n_vertices]), name="two-components")


@pytest.mark.parametrize("make", [with_hole, with_fin, two_components])
def test_poor_meshes_give_a_map_or_a_named_refusal(make):
    mesh = make()
    cfg = tiny_config()
    torch.manual_seed(0)
    net = build_model(cfg)
    try:
        saliency = eval_map(cfg, net, mesh)
    except MeshCNNInputError as refusal:
        assert mesh.name in str(refusal)
        return
    assert saliency.shape == (mesh.n_vertices,) and np.isfinite(saliency).all() and np.ptp(saliency) > 0


def test_every_weight_gets_a_finite_nonzero_gradient():
    cfg = tiny_config("region")
    mesh = noisy_ellipsoid(3, seed=15)
    heat = np.exp(-np.linalg.norm(mesh.vertices - mesh.vertices[0], axis=1) ** 2 / 0.1)
    item = prepare(cfg, mesh, target_vertex=heat, region_threshold=0.5)
    torch.manual_seed(0)
    net = build_model(cfg).train()
    batch = make_batch(cfg, [item, item], CPU, rng=np.random.default_rng(0))
    output = net(batch)
    assert output.shape == (2 * len(item["pos"]),) and torch.isfinite(output).all()
    compute_loss(cfg, output, batch).backward()
    for name, param in net.named_parameters():
        assert param.grad is not None and torch.isfinite(param.grad).all(), name
        if param.ndim > 1:  # a bias right before an instance normalisation gets none
            assert float(param.grad.abs().sum()) > 0, f"zero gradient at {name}"


def test_items_moved_to_a_device_give_the_same_batch_and_output():
    """The trainer moves every training item to an accelerator once (`data.to_device`); MeshCNN's
    batches of such items, augmented or not, equal those of the host items."""
    from methods.learning.data import draw_augmentations, to_device

    cfg = tiny_config("bce", aug_rotation="so3", aug_jitter=0.005)
    meshes = [noisy_ellipsoid(2, seed=16), noisy_ellipsoid(3, seed=17)]
    items = [prepare(cfg, m, target_vertex=(np.arange(m.n_vertices) % 50 == 0).astype(float)) for m in meshes]
    moved = [to_device(it, CPU) for it in items]
    assert torch.is_tensor(moved[0]["extra"]) and torch.is_tensor(moved[0]["target"])
    torch.manual_seed(0)
    net = build_model(cfg).eval()
    for augmentations in (None, draw_augmentations(cfg, items, np.random.default_rng(3))):
        host, device = (make_batch(cfg, group, CPU, augmentations=augmentations) for group in (items, moved))
        torch.testing.assert_close(device["x"], host["x"])
        torch.testing.assert_close(device["target"], host["target"])
        with torch.no_grad():
            torch.testing.assert_close(net(device), net(host))
