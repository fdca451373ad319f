"""`bench rescore RUN_DIR`: every finished unit's rows recomputed from its stored maps or points."""
from __future__ import annotations

from bench.cli.options import add_worker_options, cache_and_jobs, executor_scope, log_to_stderr


def add_parser(subparsers):
    parser = subparsers.add_parser("rescore", help="recompute every finished unit's rows from its stored maps (or "
                                                   "points) with the current metrics: no method runs, nothing is "
                                                   "retuned")
    parser.add_argument("run_dir", help="folder of a finished bench run")
    add_worker_options(parser)
    return parser


def run(args) -> int:
    from bench.rescore import rescore_run
    from reports.run_summary import run_summary, write_summary

    cache, jobs = cache_and_jobs(args)
    with executor_scope(args, jobs):
        results, done, kept = rescore_run(args.run_dir, jobs=jobs, cache=cache, log=log_to_stderr)
    write_summary(run_summary(args.run_dir))  # summary.json follows the rescored rows
    print(f"rescored {len(done)} unit(s) from stored maps and points: {results}")
    for line in kept:
        print(f"kept as it was: {line}")
    return 0
