"""`bench train`: train learned units into a run folder, on one process or data-parallel.

    torchrun --standalone --nproc-per-node 4 -m bench train --methods schellingformer \
        --profile paper --device cuda --out runs/paper

Every rank prepares the same data (rank 0 first, so the others read the geometry cache),
trains its share of each batch (`methods.learning.distributed`), and rank 0 alone writes the
unit's checkpoints and training log into `RUN/models/<method>/seed<k>/`. The same
`bench run ... --out RUN` afterwards finds the finished checkpoint, predicts and evaluates
the unit as usual; a killed `bench train` resumes from its last checkpoint, with any number
of processes.
"""
from __future__ import annotations

import time
from pathlib import Path

from bench.config import RunConfig
from bench.provenance import command_entry, provenance
from bench.runner import TunedF1Score, check_resumable, method_options, prepare_data, write_run_json
from bench.store import RunStore
from methods.registry import create_method, get_spec
from shapes.sample_record import LazySamples


def train_units(config: RunConfig, out: str | Path, *, jobs: int = 1, cache=None, log=print) -> list[dict]:
    """Train every (method, seed) of `config` into `out`; returns one summary per unit."""
    from methods.learning import distributed

    world = distributed.init_from_env(config.device)
    say = log if world.is_main else (lambda message: None)
    for name in config.methods:
        if not get_spec(name).learned:
            raise ValueError(f"--methods: {name!r} is not a learned method (bench ls); bench run handles it")
    store = RunStore(out)
    if world.is_main:
        store.root.mkdir(parents=True, exist_ok=True)
        previous = store.read_record() if store.has_record() else None
        check_resumable(store, config, previous)
    distributed.barrier()
    data = None
    if world.is_main:  # the other ranks then read the shapes from the geometry cache
        data = prepare_data(config, cache=cache, jobs=jobs)
    distributed.barrier()
    if data is None:
        data = prepare_data(config, cache=cache, jobs=1)
    if world.is_main and not store.has_record():
        write_run_json(store, config, data, {"provenance": provenance(), "jobs": jobs}, [], "training")
    say(f"{config.dataset}: {len(data.fit)} train + {len(data.tune)} tuning meshes, {world.size} process(es) "
        f"-> {store.root}")
    summaries = []
    for name in config.methods:
        for seed in config.seeds:
            method = create_method(name, **method_options(config, name, seed))
            start = time.perf_counter()
            method.fit(LazySamples(data.fit), seed=seed, workdir=store.model_dir(name, seed),
                       validation=LazySamples(data.tune), val_score=TunedF1Score(data.tune, config.eval))
            summary = {"unit": store.unit_name(name, seed), "world_size": world.size,
                       "fit_s": time.perf_counter() - start, **(method.training_summary or {})}
            summary.pop("rounds", None)
            say(f"{summary['unit']}: {summary.get('steps')} steps ({summary.get('stop_reason')}), best validation "
                f"F1 {summary.get('best_metric')} at step {summary.get('best_step')}, {summary['fit_s']:.1f} s on "
                f"{world.size} process(es); checkpoint {store.model_dir(name, seed) / 'best.pt'}")
            summaries.append(summary)
    if world.is_main:
        store.append_history(command_entry("train", methods=list(config.methods), seeds=list(config.seeds),
                                           world_size=world.size, trained=[s["unit"] for s in summaries]))
    return summaries
