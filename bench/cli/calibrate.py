"""`bench calibrate`: the learned methods' loss options, chosen per loss on the tuning split."""
from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

from bench.cli import values as V
from bench.cli.options import add_run_options, build_config, cache_and_jobs, executor_scope, log_to_stderr
from methods.registry import get_spec


def add_parser(subparsers):
    parser = subparsers.add_parser("calibrate", help="choose the learned methods' loss options (scale, pos_weight, "
                                                     "BCE dilation) per loss on the tuning split, the same short "
                                                     "budget for every network (resumable)")
    parser.add_argument("--methods", default="all", help="learned methods, comma-separated, or 'all' (its learned "
                                                         "ones)")
    parser.add_argument("--steps", type=V.positive_int, default=300, help="optimizer steps per network and cell")
    parser.add_argument("--no-step-stage", action="store_true",
                        help="leave out the last stage (optimizer and learning rate per network)")
    parser.add_argument("--doc", default=None,
                        help="a Markdown file whose generated block gets the calibration's tables "
                             "(docs/calibration.md is made so)")
    add_run_options(parser)
    parser.set_defaults(out="runs/calibrate")
    return parser


def run(args) -> int:
    from bench.calibrate import STEP_GRID, calibrate, learned_methods
    from reports.calibration_tables import calibration_markdown, write_doc_block

    if args.calibration:
        raise V.UsageError("--calibration: bench calibrate makes a calibration, it takes none")
    if args.doc and not Path(args.doc).is_file():
        raise V.UsageError(f"--doc {args.doc}: no such file")
    config = build_config(args)
    config = replace(config, methods=tuple(learned_methods()) if args.methods.strip() == "all" else config.methods)
    for name in config.methods:
        if not get_spec(name).learned:
            raise V.UsageError(f"--methods: {name!r} is not a learned method (bench ls)")
    cache, jobs = cache_and_jobs(args)
    with executor_scope(args, jobs):
        record = calibrate(config, args.out, steps=args.steps, jobs=jobs, cache=cache, log=log_to_stderr,
                           step_grid=None if args.no_step_stage else STEP_GRID)
    tables = calibration_markdown(record)
    print(tables)
    if args.doc:
        write_doc_block(args.doc, tables)
    print(f"\nchosen per loss: {json.dumps(record['chosen'])}\nchosen per network: "
          f"{json.dumps(record['chosen_per_method'])}\ncalibration: {Path(args.out) / 'calibration.json'} "
          f"(bench run --calibration FILE [--calibration-choice per-network] applies it)")
    return 0
