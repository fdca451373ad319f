"""EdgeConv without materialised edges (methods.learning.edge_reduce, folded_bn) against the
per-edge definition max_j MLP(cat(x_j - x_i, x_i)) (Wang et al. 2019, Eq. 7-8): outputs,
gradients and BatchNorm running statistics, in train and eval mode, float64 and float32."""
from __future__ import annotations

import copy

import pytest

torch = pytest.importorskip("torch")

from methods.learning import edge_reduce  # noqa: E402
from methods.learning.dgcnn import DGCNNNet, EdgeConv  # noqa: E402
from methods.learning.ops import gather  # noqa: E402

# Relative to the largest magnitude of the compared tensor.
TOLERANCE = {torch.float64: 1e-10, torch.float32: 1e-5}
ERRORS: dict = {}  # measured relative errors, by dtype


pytestmark = pytest.mark.usefixtures("one_thread")


def per_edge_definition(layer: EdgeConv, x: torch.Tensor, nbr: torch.Tensor) -> torch.Tensor:
    """max_j MLP(cat(x_j - x_i, x_i)) on the (N, k, 2C) edge tensor, literally."""
    centre = x.unsqueeze(1).expand(-1, nbr.shape[1], -1)
    return layer.mlp(torch.cat([gather(x, nbr) - centre, centre], -1)).max(1).values


def _randomise_bn(layer: EdgeConv, seed: int) -> None:
    """Gammas of both signs, non-trivial betas and running statistics."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for module in layer.mlp:
            if isinstance(module, torch.nn.BatchNorm1d):
                module.weight.copy_(torch.rand(module.num_features, generator=g) * 2 - 1)
                module.bias.copy_(torch.randn(module.num_features, generator=g))
                module.running_mean.copy_(torch.randn(module.num_features, generator=g))
                module.running_var.copy_(torch.rand(module.num_features, generator=g) + 0.5)


def _graph(n: int, k: int, seed: int, repeats: bool) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    nbr = torch.randint(0, n, (n, k), generator=g)
    if repeats:  # a short level repeats its last real neighbour (ops.build_level_plan)
        nbr[: n // 3, k // 2:] = nbr[: n // 3, k // 2 - 1: k // 2]
    return nbr


def _close(a: torch.Tensor, b: torch.Tensor, dtype) -> float:
    a, b = a.detach(), b.detach()
    scale = max(1.0, float(b.abs().max()))
    err = float((a - b).abs().max()) / scale
    ERRORS.setdefault(dtype, []).append(err)
    assert err <= TOLERANCE[dtype], err
    return err


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
@pytest.mark.parametrize("channels", [[12, 10], [9]], ids=["two-layer", "one-layer"])
@pytest.mark.parametrize("training", [True, False], ids=["train", "eval"])
@pytest.mark.parametrize("repeats", [False, True], ids=["distinct", "repeated-neighbours"])
def test_pointwise_edgeconv_is_the_per_edge_definition(dtype, channels, training, repeats, monkeypatch):
    monkeypatch.setattr(edge_reduce, "BLOCK_ELEMENTS", 700)  # many blocks, a ragged last one
    n, k, c = 83, 7, 5
    torch.manual_seed(1)
    x = torch.randn(n, c, dtype=dtype) * 3 + 1
    nbr = _graph(n, k, 2, repeats)
    reference = EdgeConv(c, channels, "per_edge").to(dtype)
    _randomise_bn(reference, 3)
    pointwise = copy.deepcopy(reference)
    pointwise.implementation = "pointwise"
    reference.train(training)
    pointwise.train(training)
    x_ref, x_new = x.clone().requires_grad_(), x.clone().requires_grad_()
    expected = per_edge_definition(reference, x_ref, nbr)
    got = pointwise(x_new, nbr)
    weights = torch.randn(expected.shape, dtype=dtype)
    (expected * weights).sum().backward()
    (got * weights).sum().backward()
    _close(got, expected, dtype)
    _close(x_new.grad, x_ref.grad, dtype)
    for (_, p_ref), (_, p_new) in zip(reference.named_parameters(), pointwise.named_parameters(), strict=True):
        _close(p_new.grad, p_ref.grad, dtype)
    for (name, b_ref), (_, b_new) in zip(reference.named_buffers(), pointwise.named_buffers(), strict=True):
        assert b_new.dtype == b_ref.dtype, name
        _close(b_new.double(), b_ref.double(), dtype)
    if training:
        assert int(pointwise.mlp[1].num_batches_tracked) == 1


def test_the_per_edge_option_is_the_per_edge_definition():
    torch.manual_seed(0)
    layer = EdgeConv(4, [6, 6], "per_edge").double().train()
    x, nbr = torch.randn(30, 4, dtype=torch.float64), _graph(30, 5, 0, False)
    expected = per_edge_definition(copy.deepcopy(layer), x, nbr)
    assert torch.allclose(layer(x, nbr), expected, rtol=1e-12, atol=1e-12)


def test_nothing_per_edge_is_kept_for_the_backward_pass():
    """Every tensor autograd saves in the pointwise forward is O(N C), none (N, k, C)."""
    n, k, c = 400, 16, 8
    x = torch.randn(n, c, requires_grad=True)
    nbr = _graph(n, k, 0, False)
    for channels in ([c, c], [c]):
        layer = EdgeConv(c, channels).train()
        sizes: list[int] = []

        def pack(t, sizes=sizes):
            sizes.append(t.numel())
            return t

        with torch.autograd.graph.saved_tensors_hooks(pack, lambda t: t):
            out = layer(x, nbr)
        out.sum().backward()
        assert sizes and max(sizes) <= n * max(k, c), (channels, max(sizes))
        per_edge = EdgeConv(c, channels, "per_edge").train()
        sizes.clear()
        with torch.autograd.graph.saved_tensors_hooks(pack, lambda t: t):
            per_edge(x, nbr)
        assert max(sizes) >= n * k * c  # the check sees the edge tensors when they are there


def test_first_argmax_is_torch_max_with_ties():
    torch.manual_seed(0)
    z = torch.randint(0, 3, (40, 9, 6)).float()  # many ties
    values, index = edge_reduce.first_argmax(z)
    expected = z.max(1)
    assert torch.equal(values, expected.values)
    assert torch.equal(index, torch.argmax((z == values.unsqueeze(1)).to(torch.uint8), 1))
    assert torch.equal(z.gather(1, index.unsqueeze(1)).squeeze(1), values)
    first = torch.stack([torch.nonzero(z[i, :, ch] == values[i, ch])[0, 0]
                         for i in range(40) for ch in range(6)]).view(40, 6)
    assert torch.equal(index, first)


@pytest.mark.parametrize("training", [True, False], ids=["train", "eval"])
def test_dgcnn_with_either_edgeconv_is_the_same_network(training):
    """Same parameter names and shapes (checkpoints load either way), same outputs and gradients."""
    from methods.learning.ops import knn_chunked

    torch.manual_seed(0)
    reference = DGCNNNet(6, k=6, emb=16, width=0.25, dropout=0.0, edgeconv="per_edge").double()
    pointwise = DGCNNNet(6, k=6, emb=16, width=0.25, dropout=0.0)
    pointwise.load_state_dict(reference.state_dict())  # strict: names and shapes agree
    pointwise.double()
    x = torch.randn(70, 6, dtype=torch.float64)
    offsets = [30, 70]
    nbr = torch.cat([knn_chunked(x[:30, :3], 6), knn_chunked(x[30:, :3], 6) + 30])
    batch = {"x": x, "levels": [{"nbr": nbr}], "offsets": [offsets]}
    reference.train(training)
    pointwise.train(training)
    expected, got = reference(batch), pointwise(batch)
    expected.square().sum().backward()
    got.square().sum().backward()
    assert torch.allclose(got, expected, rtol=1e-10, atol=1e-10)
    for (name, p_ref), (_, p_new) in zip(reference.named_parameters(), pointwise.named_parameters(), strict=True):
        assert torch.allclose(p_new.grad, p_ref.grad, rtol=1e-9, atol=1e-9), name
    for (name, b_ref), (_, b_new) in zip(reference.state_dict().items(), pointwise.state_dict().items(),
                                         strict=True):
        assert torch.allclose(b_new.double(), b_ref.double(), rtol=1e-10, atol=1e-10), name


def test_unknown_implementation_is_refused():
    with pytest.raises(ValueError):
        EdgeConv(3, [4], "materialised")
