"""`bench run`: methods on a dataset into a run folder (resumable), then the results table."""
from __future__ import annotations

import json
from pathlib import Path

from bench.cli.options import (
    add_format_option,
    add_perturb_options,
    add_run_options,
    build_config,
    cache_and_jobs,
    executor_scope,
    log_to_stderr,
)
from bench.store import RunStore


def add_parser(subparsers):
    parser = subparsers.add_parser("run", help="run methods on a dataset and print the results table")
    parser.add_argument("--methods", default="all", help="'all' or a comma-separated list (see bench ls); "
                        "variants as name[key=value,...]")
    add_run_options(parser)
    add_perturb_options(parser, default=None)
    add_format_option(parser, "the summary printed at the end: Markdown tables, or the JSON of RUN_DIR/summary.json "
                              "(per method: mean, CI and n of each metric, seeds, chosen t and d; the paired "
                              "differences)")
    return parser


def run(args) -> int:
    from bench.runner import run as run_grid
    from reports.run_summary import run_summary, summary_markdown, summary_record, write_summary

    config = build_config(args)
    perturbations = getattr(args, "perturb", None)
    cache, jobs = cache_and_jobs(args)
    with executor_scope(args, jobs):
        results = run_grid(config, args.out, jobs=jobs, cache=cache, log=log_to_stderr)
        if perturbations:
            from bench.robustness import run_robustness

            results = run_robustness(args.out, perturbations, seed=args.perturb_seed, jobs=jobs, cache=cache,
                                     log=log_to_stderr)
    summary = run_summary(args.out)
    summary_file = write_summary(summary)
    if getattr(args, "format", "markdown") == "json":  # bench ablation shares this command without the option
        print(json.dumps(summary_record(summary), indent=1, allow_nan=False))
        return 0
    print(f"\n## {summary.data.dataset} test split: {Path(args.out)}\n")
    print(summary_markdown(summary))
    print(f"\nper-mesh rows: {results}\nsummary: {summary_file}\nrun record: {RunStore(args.out).record_path}")
    return 0
