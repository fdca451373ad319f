"""The quick profile's training step of each learned network, eager against torch.compile.

One optimizer step as the trainer takes it (`methods.learning.loop`: forward, loss, backward,
gradient clip, AdamW), on real batches: 8 meshes of the synthetic dataset prepared by the
trainer's `prepare_samples`, batches of 4 in the trainer's seeded order with its seeded
augmentation (`draw_augmentations`, `make_batch`). Every mesh has more faces and vertices than
`max_points`, so every batch has the same shapes (4 x 1,024 points; MeshCNN's edge counts
change with its pooling at every step).

What is compiled (`compile_for`): the whole network for SchellingFormer, PointNet++ and DGCNN,
as the trainer compiles it (`methods.learning.compiled.compile_network`: dropout draws torch's own
random numbers, so both draw the same masks); for MeshCNN each convolution block and the head
(its pooling is Python on the host), with dynamic shapes. The optimizer step stays eager in both.

Each network runs in two child processes on one fresh inductor cache: the first compiles into
the empty cache ("cold"), the second compiles again from that cache ("warm") and then times
the steps. The timed steps interleave the eager and the compiled model step by step (the order
alternating), at each thread count, so the machine's load falls on both alike; the ratio is
that of the two medians. Compile seconds are the first compiled step's time less a steady
step, wall and CPU (this process and the compiler's child processes), with inductor compiling
on one thread. The first compiled step at each further thread count is timed too
(`recompile_wall`: inductor generates code for a thread count). The compiled run also reports
its graphs, graph breaks and recompiles, the
relative difference of its first loss from the eager one (same weights, same batch), and
whether a second compiled model from the same seed repeats its first losses bit for bit.

    python -m tests.benchmarks.compiled_step                      # every network, threads 1 and 2
    python -m tests.benchmarks.compiled_step --networks schellingformer --dynamic
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from methods.learning.compiled import compile_unavailable

NETWORKS = {"schellingformer": "region", "pointnet2": "bce", "dgcnn": "bce", "meshcnn": "bce"}
N_MESHES = 8


def prepared(network: str):
    """(config, prepared items) of `network` at the quick profile on the first synthetic meshes."""
    from methods.learning.config import resolve_config
    from methods.learning.data import prepare_samples
    from shapes.catalog import load_samples

    cfg = resolve_config(network, NETWORKS[network], "quick", progress=False)
    return cfg, prepare_samples(cfg, load_samples("synthetic", n_shapes=N_MESHES))


def compile_for(cfg, net, dynamic: bool | None):
    """The module the step calls: `net` compiled whole as the trainer compiles it
    (`methods.learning.compiled.compile_network`), or MeshCNN's blocks compiled in place."""
    from methods.learning.compiled import compile_network

    if cfg.model != "meshcnn":
        return compile_network(net, dynamic)
    from methods.learning.meshcnn import ResidualConvs

    for module in net.modules():
        if isinstance(module, ResidualConvs) or module is net.head:
            module.compile(dynamic=True if dynamic is None else dynamic)
    return net


class Stepper:
    """A seeded network and its optimizer, stepping through the trainer's batches."""

    def __init__(self, cfg, items, compiled: bool, dynamic: bool | None) -> None:
        import torch

        from methods.learning.loop import make_optimizer
        from methods.learning.network import build_model

        torch.manual_seed(cfg.seed)
        self.cfg, self.items, self.step_index = cfg, items, 0
        self.net = build_model(cfg).train()
        self.optimizer = make_optimizer(cfg, self.net)
        self.model = compile_for(cfg, self.net, dynamic) if compiled else self.net
        self.shapes: set[tuple] = set()

    def __call__(self) -> float:
        import torch

        from methods.learning.data import draw_augmentations, make_batch
        from methods.learning.loop import clip_gradients
        from methods.learning.network import compute_loss

        cfg, step = self.cfg, self.step_index
        self.step_index += 1
        n_batches = len(self.items) // cfg.batch_size
        epoch, position = divmod(step, n_batches)
        order = np.random.default_rng([cfg.seed, epoch, 2]).permutation(len(self.items))
        chunk = [self.items[i] for i in order[position * cfg.batch_size:(position + 1) * cfg.batch_size]]
        augmentations = draw_augmentations(cfg, chunk, np.random.default_rng([cfg.seed, step, 1]))
        torch.manual_seed(cfg.seed * 1_000_003 + step)
        batch = make_batch(cfg, chunk, torch.device("cpu"), augmentations=augmentations)
        self.shapes.add(tuple(batch["x"].shape))
        loss = compute_loss(cfg, self.model(batch), batch)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        clip_gradients(cfg, self.net)
        self.optimizer.step()
        return float(loss.detach())


def _cpu_seconds() -> float:
    """CPU seconds of this process (every thread) and of its finished child processes."""
    t = os.times()
    return time.process_time() + t.children_user + t.children_system


def _timed(fn) -> tuple[float, float, float]:
    wall, cpu = time.perf_counter(), _cpu_seconds()
    value = fn()
    return value, time.perf_counter() - wall, _cpu_seconds() - cpu


def child(network: str, dynamic: bool | None, timed: bool, threads: list[int], pairs: int) -> dict:
    """One network in this process: compile (and time, when `timed`); a JSON-ready dict."""
    import torch
    from torch._dynamo.utils import counters

    torch.set_num_threads(threads[0])
    cfg, items = prepared(network)
    eager, compiled = Stepper(cfg, items, False, dynamic), Stepper(cfg, items, True, dynamic)
    eager_first, eager_wall, _ = _timed(eager)
    compiled_first, first_wall, first_cpu = _timed(compiled)
    second_wall = _timed(compiled)[1]
    out: dict = {"network": network, "dynamic": dynamic, "points": cfg.max_points, "batch": cfg.batch_size,
                 "first_step_wall": first_wall, "first_step_cpu": first_cpu, "second_step_wall": second_wall,
                 "eager_first_step_wall": eager_wall,
                 "first_loss_relative_difference": abs(compiled_first - eager_first) / max(abs(eager_first), 1e-30)}
    if timed:
        eager()  # both at the same step count again
        out["timings"] = {}
        for n in threads:
            torch.set_num_threads(n)
            eager()
            _, recompile_wall, recompile_cpu = _timed(compiled)
            eager(), compiled()
            rows: dict[str, list] = {"eager_wall": [], "eager_cpu": [], "compiled_wall": [], "compiled_cpu": []}
            for i in range(pairs):
                for kind in (("eager", "compiled") if i % 2 == 0 else ("compiled", "eager")):
                    _, wall, cpu = _timed(eager if kind == "eager" else compiled)
                    rows[f"{kind}_wall"].append(wall)
                    rows[f"{kind}_cpu"].append(cpu)
            medians = {k: float(np.median(v)) for k, v in rows.items()}
            medians["ratio_wall"] = medians["eager_wall"] / medians["compiled_wall"]
            medians["ratio_cpu"] = medians["eager_cpu"] / medians["compiled_cpu"]
            medians["recompile_wall"], medians["recompile_cpu"] = recompile_wall, recompile_cpu
            out["timings"][str(n)] = medians
        out.update(_compile_counts(counters))
        torch.set_num_threads(threads[0])
        again = Stepper(cfg, items, True, dynamic)
        first_losses = [again() for _ in range(3)]
        replay = Stepper(cfg, items, True, dynamic)
        out["repeatable"] = first_losses == [replay() for _ in range(3)]
        out["shapes"] = len(compiled.shapes)
    else:
        out.update(_compile_counts(counters))
    return out


def _compile_counts(counters) -> dict:
    """Graphs compiled so far, graph breaks and recompiles (torch._dynamo's counters)."""
    return {"graphs": int(counters["stats"].get("unique_graphs", 0)),
            "graph_breaks": int(sum(counters["graph_break"].values())),
            "recompiles": int(sum(counters["recompiles"].values()))}


def run(networks: list[str], dynamic: bool | None, threads: list[int], pairs: int) -> list[dict]:
    """Every network: a cold child and a warm timed child on one fresh cache (module docstring)."""
    results = []
    for network in networks:
        with tempfile.TemporaryDirectory(prefix="inductor-") as cache:
            env = {**os.environ, "TORCHINDUCTOR_CACHE_DIR": cache, "TORCHINDUCTOR_COMPILE_THREADS": "1",
                   "TORCHINDUCTOR_FX_GRAPH_CACHE": "1", "TORCHINDUCTOR_AUTOGRAD_CACHE": "1"}
            row: dict = {}
            for timed in (False, True):
                command = [sys.executable, "-m", "tests.benchmarks.compiled_step", "--child", network,
                           "--threads", *map(str, threads), "--pairs", str(pairs)]
                if dynamic is not None:
                    command.append("--dynamic" if dynamic else "--static")
                if timed:
                    command.append("--timed")
                done = subprocess.run(command, env=env, capture_output=True, text=True,
                                      cwd=Path(__file__).resolve().parents[2])
                if done.returncode:
                    raise RuntimeError(f"{network}: {done.stderr[-4000:]}")
                result = json.loads(done.stdout.strip().splitlines()[-1])
                row["warm" if timed else "cold"] = result
            results.append(row)
            print(json.dumps(row), flush=True)
    return results


def table(results: list[dict]) -> str:
    """Markdown: one row per network and thread count. Compile seconds, wall (CPU): into an empty
    cache / from the filled cache at the first thread count, the first step at a further one."""
    lines = ["| network | threads | eager s | compiled s | ratio (wall) | ratio (CPU) | compile s, cold / warm "
             "| graphs | breaks | first-loss rel. diff | repeatable |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in results:
        cold, warm = row["cold"], row["warm"]
        first = next(iter(warm["timings"]))
        steady = warm["timings"][first]["compiled_wall"]
        for threads, t in warm["timings"].items():
            if threads == first:
                compile_s = (f"{cold['first_step_wall'] - steady:.0f} ({cold['first_step_cpu']:.0f}) / "
                             f"{warm['first_step_wall'] - steady:.0f} ({warm['first_step_cpu']:.0f})")
            else:
                compile_s = f"{t['recompile_wall'] - t['compiled_wall']:.0f} ({t['recompile_cpu']:.0f})"
            lines.append(
                f"| {warm['network']} | {threads} | {t['eager_wall']:.3f} | {t['compiled_wall']:.3f} "
                f"| {t['ratio_wall']:.2f} | {t['ratio_cpu']:.2f} | {compile_s} | {warm['graphs']} "
                f"| {warm['graph_breaks']} | {warm['first_loss_relative_difference']:.1e} | {warm['repeatable']} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--networks", nargs="+", default=list(NETWORKS), choices=list(NETWORKS))
    parser.add_argument("--threads", nargs="+", type=int, default=[1, 2])
    parser.add_argument("--pairs", type=int, default=20, help="timed eager / compiled step pairs per thread count")
    shape = parser.add_mutually_exclusive_group()
    shape.add_argument("--dynamic", action="store_const", const=True, dest="dynamic")
    shape.add_argument("--static", action="store_const", const=False, dest="dynamic")
    parser.add_argument("--child", choices=list(NETWORKS), help=argparse.SUPPRESS)
    parser.add_argument("--timed", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--json", type=Path, help="also write the results here")
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.child, args.dynamic, args.timed, args.threads, args.pairs)))
        return
    if reason := compile_unavailable():
        raise SystemExit(reason)
    results = run(args.networks, args.dynamic, args.threads, args.pairs)
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    print(table(results))


if __name__ == "__main__":
    main()
