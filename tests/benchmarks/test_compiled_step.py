"""One quick-profile training step of the networks `SCHELLING_COMPILE` offers (SchellingFormer,
PointNet++), eager and compiled as the trainer compiles them (`methods.learning.compiled`): batches
of 4 x 1,024 points of synthetic meshes in the trainer's order and augmentation, one torch thread.
Both kinds of a network are in one group, so `make benchmarks` shows their ratio. The compile
happens in the untimed warm-up (minutes with an empty inductor cache). Compile seconds, every
network, two thread counts and interleaved timings: `python -m tests.benchmarks.compiled_step`."""
from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from methods.learning.compiled import COMPILABLE, compile_unavailable  # noqa: E402
from tests.benchmarks.compiled_step import Stepper, prepared  # noqa: E402

if reason := compile_unavailable():
    pytest.skip(reason, allow_module_level=True)


@pytest.fixture(scope="module")
def batches():
    return {}


@pytest.mark.benchmark
@pytest.mark.parametrize("kind", ["eager", "compiled"])
@pytest.mark.parametrize("network", COMPILABLE)
def test_compiled_training_step(benchmark, batches, network, kind):
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        if network not in batches:
            batches[network] = prepared(network)
        benchmark.group = f"compiled-step-{network}-4x1024"
        step = Stepper(*batches[network], kind == "compiled", None)
        step()  # the compile, for the compiled kind
        step()
        benchmark.pedantic(step, rounds=10)
    finally:
        torch.set_num_threads(previous)
