"""`bench train`: learned units into a run folder, data-parallel under torchrun.

    torchrun --nproc-per-node N -m bench train --methods schellingformer --profile paper --out RUN
"""
from __future__ import annotations

from dataclasses import replace

from bench.cli.options import add_run_options, build_config, cache_and_jobs, log_to_stderr
from methods.registry import get_spec


def add_parser(subparsers):
    parser = subparsers.add_parser("train", help="train learned units into a run folder, data-parallel under "
                                                 "torchrun (gloo on CPU, nccl on CUDA); bench run then predicts "
                                                 "and evaluates them")
    parser.add_argument("--methods", required=True, help="learned method(s), comma-separated (see bench ls), or "
                                                         "'all' for the learned methods of 'all'")
    add_run_options(parser, executor=False)
    return parser


def run(args) -> int:
    from bench.train import train_units

    config = build_config(args)
    if args.methods.strip() == "all":  # every learned method of 'all'
        config = replace(config, methods=tuple(m for m in config.methods if get_spec(m).learned))
    cache, jobs = cache_and_jobs(args)
    train_units(config, args.out, jobs=jobs, cache=cache, log=log_to_stderr)
    return 0
