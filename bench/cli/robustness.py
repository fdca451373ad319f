"""`bench robustness RUN_DIR`: a finished run's units scored on perturbed copies of its test meshes."""
from __future__ import annotations

from pathlib import Path

from bench.cli.options import add_perturb_options, add_worker_options, cache_and_jobs, executor_scope, log_to_stderr


def add_parser(subparsers):
    parser = subparsers.add_parser("robustness", help="score a finished run's units on perturbed copies of its "
                                                      "test meshes (no refitting, no retuning; resumable)")
    parser.add_argument("run_dir", help="folder of a finished bench run")
    add_perturb_options(parser, default="all")
    add_worker_options(parser)
    return parser


def run(args) -> int:
    from bench.robustness import run_robustness
    from bench.store import load_results
    from reports.robustness import summary_table

    cache, jobs = cache_and_jobs(args)
    with executor_scope(args, jobs):
        results = run_robustness(args.run_dir, args.perturb, seed=args.perturb_seed, jobs=jobs, cache=cache,
                                 log=log_to_stderr)
    print(f"\n## robustness: {Path(args.run_dir)}\n")
    print(summary_table(load_results(results)).to_markdown())
    print(f"\nper-mesh rows: {results}\nfigures and tables: bench report {args.run_dir}")
    return 0
