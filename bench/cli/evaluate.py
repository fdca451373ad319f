"""`bench evaluate`: predictions made elsewhere (one file per mesh id) scored as a method of a run folder."""
from __future__ import annotations

import sys

from bench.cli.options import add_run_options, build_config, cache_and_jobs, executor_scope, log_to_stderr
from bench.store import RunStore


def add_parser(subparsers):
    parser = subparsers.add_parser("evaluate", help="score predictions made elsewhere (one file per mesh id) as a "
                                                    "method of a run folder")
    parser.add_argument("--predictions", required=True, help="folder of <mesh id>.npy / .txt files")
    parser.add_argument("--name", required=True, help="the method label in results and reports")
    parser.add_argument("--kind", default="saliency", choices=("saliency", "points"),
                        help="saliency: one value per vertex (tuning and test meshes, (t, d) tuned like a "
                             "built-in method); points: vertex ids or x y z positions (test meshes, scored as given)")
    add_run_options(parser)
    parser.set_defaults(dataset=None)
    return parser


def run(args) -> int:
    from bench.external import PredictionError, evaluate_predictions
    from reports.run_summary import run_summary, summary_markdown, write_summary

    store = RunStore(args.out)
    config = None
    if store.has_record():
        existing = store.read_record().get("config", {}).get("dataset")
        if args.dataset is not None and build_config(args).dataset != existing:
            raise PredictionError(f"{args.out} holds a run on {existing}, not {args.dataset}: drop --dataset or "
                                  f"choose another --out")
        print(f"{args.out}: adding {args.name} with that run's dataset, split and metric settings", file=sys.stderr)
    else:
        args.dataset = args.dataset or "synthetic"
        config = build_config(args)
    cache, jobs = cache_and_jobs(args)
    with executor_scope(args, jobs):
        evaluate_predictions(args.predictions, name=args.name, kind=args.kind, out=args.out,
                             config=config, jobs=jobs, cache=cache, log=log_to_stderr)
    summary = run_summary(args.out)
    write_summary(summary)  # summary.json follows the rows it summarises
    print(summary_markdown(summary))
    return 0
