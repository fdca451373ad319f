"""The opt-in compiled training step (`methods.learning.compiled`): which networks it takes, that
its masked batch norm is the eager one, that the networks it takes trace as one graph, and that
the trainer and the run's float kernels record it. Tracing uses dynamo's "eager" backend (no
code is generated), so these run in seconds; the speed of the generated code is measured by
tests/benchmarks/compiled_step.py, and the golden check under it by tests/test_golden.py."""
from __future__ import annotations

import copy
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from methods.learning import compiled  # noqa: E402
from methods.learning.config import resolve_config  # noqa: E402
from methods.learning.data import make_batch, prepare, vertex_target  # noqa: E402
from methods.learning.layers import BN  # noqa: E402
from methods.learning.network import build_model, compute_loss  # noqa: E402
from methods.registry import create_method  # noqa: E402
from tests.meshes import REPO, bumpy_sphere  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_thread")

KINDS = {"schellingformer": "region", "pointnet2": "bce"}


@pytest.fixture
def compiler_present(monkeypatch):
    """These tests read the names and trace with dynamo's eager backend, which generates no
    code: they stand in for a machine that can compile, whatever this one has."""
    monkeypatch.setattr(compiled, "compile_unavailable", lambda: None)


def test_the_environment_names_the_compiled_networks(monkeypatch, compiler_present):
    monkeypatch.delenv(compiled.ENV, raising=False)
    assert compiled.compiled_networks() == ()
    monkeypatch.setenv(compiled.ENV, " schellingformer, pointnet2,")
    assert compiled.compiled_networks() == ("pointnet2", "schellingformer")
    monkeypatch.setenv(compiled.ENV, "schellingformer,dgcnn")
    with pytest.raises(ValueError, match="dgcnn cannot be compiled"):
        compiled.compiled_networks()


def test_only_the_named_built_in_networks_compile(monkeypatch, compiler_present):
    monkeypatch.setenv(compiled.ENV, "schellingformer")
    assert compiled.compiles(resolve_config("schellingformer", "region", "tiny"))
    assert not compiled.compiles(resolve_config("pointnet2", "bce", "tiny"))
    plugin = resolve_config("schellingformer", "region", "tiny", network="mypackage.nets:build")
    assert not compiled.compiles(plugin)


def test_weighted_batch_norm_is_the_counted_rows_one():
    """`BN._weighted` (inside compiled networks) gives the outputs, gradients and running
    statistics of the boolean-indexed statistics of eager training (`BN._synced`)."""
    torch.manual_seed(0)
    rows = torch.randn(40, 6) * 3 + 1
    counted = torch.ones(40, dtype=torch.bool)
    counted[::4] = False
    rows[~counted] += 50.0  # padding rows far off: statistics that counted them would be far off too
    upstream = torch.randn(40, 6)
    results = []
    for kind in ("weighted", "synced"):
        bn = BN(6).train()
        torch.manual_seed(1)  # the same affine parameters for both
        with torch.no_grad():
            bn.weight.uniform_(0.5, 2.0)
            bn.bias.uniform_(-1.0, 1.0)
        x = rows.clone().requires_grad_(True)
        out = bn._weighted(x, counted) if kind == "weighted" else bn._synced(x, counted)
        (out * upstream).sum().backward()
        results.append((out.detach(), x.grad, bn.weight.grad, bn.running_mean.clone(), bn.running_var.clone()))
    for weighted, synced in zip(*results, strict=True):
        assert torch.allclose(weighted, synced, rtol=1e-5, atol=1e-5)
    assert not torch.allclose(results[0][3], rows.mean(0) * 0.1, atol=1e-2)  # the padding rows are left out


def _tiny_batch(name: str):
    cfg = resolve_config(name, KINDS[name], "tiny", dropout=0.0)
    sample = bumpy_sphere(0)
    items = [prepare(cfg, sample.mesh, target_vertex=vertex_target(cfg, sample.mesh, sample.gt_points, None),
                     fps_start=s) for s in (0, 3)]
    return cfg, make_batch(cfg, items, torch.device("cpu"), np.random.default_rng(0))


@pytest.mark.parametrize("name", list(KINDS))
def test_a_compiled_network_is_one_graph_with_the_eager_numbers(name):
    """The training forward and backward trace without a graph break (fullgraph), masked
    levels included, and give the eager loss and gradients."""
    cfg, batch = _tiny_batch(name)
    masks = [lv[key] for lv in batch["levels"] for key in ("mask", "down_mask") if key in lv]
    assert any(not bool(m.all()) for m in masks)  # a level padded to k neighbours: the masked BN path
    torch.manual_seed(0)
    eager = build_model(cfg).train()
    traced_net = copy.deepcopy(eager)
    traced = torch.compile(traced_net, backend="eager", fullgraph=True)
    losses = []
    for model in (eager, traced):
        loss = compute_loss(cfg, model(batch), batch)
        loss.backward()
        losses.append(float(loss.detach()))
    assert losses[1] == pytest.approx(losses[0], rel=1e-5)
    # the whole gradient to float32 rounding (measured 4e-5 and 9e-5 relative; the biases ahead
    # of a batch norm have gradients of rounding size, so no per-parameter relative bound)
    g_eager, g_traced = (torch.cat([p.grad.flatten() for p in net.parameters()]) for net in (eager, traced_net))
    assert float((g_eager - g_traced).norm() / g_eager.norm()) < 5e-4
    for b, c in zip(eager.buffers(), traced_net.buffers(), strict=True):
        assert torch.allclose(b.double(), c.double(), rtol=1e-5, atol=1e-6)


def test_the_trainer_compiles_the_named_network_and_says_so(monkeypatch, compiler_present):
    calls = []

    def traced(net):
        calls.append(type(net).__name__)
        return torch.compile(net, backend="eager")

    monkeypatch.setattr(compiled, "compile_network", traced)
    monkeypatch.setenv(compiled.ENV, "schellingformer")
    samples = [bumpy_sphere(i) for i in range(2)]
    kw = {"profile": "tiny", "epochs": 1}
    fitted = create_method("schellingformer", **kw)
    fitted.fit(samples, seed=0)
    assert calls == ["SchellingFormerNet"]
    assert fitted.training_summary["compiled_step"] == compiled.BACKEND
    other = create_method("pointnet2", **kw)
    other.fit(samples, seed=0)
    assert calls == ["SchellingFormerNet"] and "compiled_step" not in other.training_summary


def test_the_float_kernels_record_compiled_steps(monkeypatch, compiler_present):
    from bench.provenance import float_kernels

    monkeypatch.delenv(compiled.ENV, raising=False)
    eager = float_kernels()
    assert "compiled_step" not in eager  # an eager run's record is what it always was
    monkeypatch.setenv(compiled.ENV, "pointnet2")
    record = float_kernels()
    assert record["compiled_step"]["networks"] == ["pointnet2"]
    assert record["compiled_step"]["backend"] == "inductor"
    assert {k: v for k, v in record.items() if k != "compiled_step"} == eager


def test_no_compiler_is_a_clear_error(monkeypatch):
    monkeypatch.setenv(compiled.ENV, "schellingformer")
    monkeypatch.setenv("CXX", "no-such-compiler-here")
    assert not compiled.compile_available()
    with pytest.raises(ValueError, match="needs a C.. compiler on PATH .no-such-compiler-here not found"):
        compiled.compiled_networks()



def test_no_vector_instruction_set_is_a_clear_error():
    """With no vector ISA for inductor (here forced by ATEN_CPU_CAPABILITY=default, in a child
    process so that this one keeps its kernels) the scalar C++ it generates for these networks
    does not compile: refused in one line, not a compiler dump."""
    if shutil.which(os.environ.get("CXX", "g++")) is None:
        pytest.skip("no C++ compiler: that error comes first")
    probe = ("from methods.learning import compiled\n"
             "assert not compiled.compile_available()\n"
             "try:\n    compiled.compiled_networks()\nexcept ValueError as error:\n    print(error)\n")
    env = {**os.environ, compiled.ENV: "pointnet2", "ATEN_CPU_CAPABILITY": "default", "PYTHONPATH": str(REPO)}
    done = subprocess.run([sys.executable, "-c", probe], cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "no vector instruction set here (ATEN_CPU_CAPABILITY=default)" in done.stdout
    assert done.stdout.startswith(f"{compiled.ENV}: ") and done.stdout.count("\n") == 1
