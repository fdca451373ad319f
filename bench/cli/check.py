"""`bench check RUN_DIR --golden FILE [--update]`: a run's aggregated numbers against a golden file.

Returns 1 and prints the differences on any regression; only `--update` writes the golden file.
"""
from __future__ import annotations

import sys
from pathlib import Path

from bench.cli import values as V
from bench.store import RunStore


def add_parser(subparsers):
    parser = subparsers.add_parser("check", help="compare a run's aggregated numbers with a golden file")
    parser.add_argument("run_dir", metavar="RUN_DIR", help="a finished run folder")
    parser.add_argument("--golden", required=True, metavar="FILE", help="golden JSON file")
    parser.add_argument("--update", action="store_true",
                        help="rewrite the golden file from RUN_DIR (the only way it is written)")
    parser.add_argument("--tol-deterministic", type=float, default=None,
                        help="with --update: tolerance of deterministic methods' metrics (default 1e-9)")
    parser.add_argument("--tol-learned", type=float, default=None,
                        help="with --update: tolerance of trained learned methods' metrics, compared on the "
                             "golden's float kernels only (default 1e-9)")
    parser.add_argument("--tol", action="append", type=V.tolerance_override, metavar="PATTERN=TOL",
                        help="with --update: per-entry override, fnmatch pattern (repeatable), e.g. 'msg/*=1e-6'")
    return parser


def run(args) -> int:
    run_dir, golden_path = Path(args.run_dir), Path(args.golden)
    store = RunStore(run_dir)
    if not store.has_record() or not store.results_path.exists():
        print(f"bench: error: {run_dir} is not a run folder (no {store.record_path.name} / "
              f"{store.results_path.name})", file=sys.stderr)
        return 2
    if args.update:
        return update(args, run_dir, golden_path)
    return compare(run_dir, golden_path)


def update(args, run_dir: Path, golden_path: Path) -> int:
    """Rewrite the golden file from the run, keeping its tolerance policy unless options change it."""
    from reports.golden import make_golden, read_golden, write_golden

    policy = {}
    if golden_path.exists():
        try:
            policy = dict(read_golden(golden_path).get("tolerance_policy") or {})
        except ValueError:
            policy = {}
    if args.tol_deterministic is not None:
        policy["deterministic"] = args.tol_deterministic
    if args.tol_learned is not None:
        policy["learned"] = args.tol_learned
    if args.tol:
        policy["overrides"] = {**(policy.get("overrides") or {}), **dict(args.tol)}
    golden = make_golden(run_dir, tolerances=policy)
    write_golden(golden_path, golden)
    print(f"golden file written: {golden_path} ({len(golden['entries'])} entries from {run_dir})")
    return 0


def compare(run_dir: Path, golden_path: Path) -> int:
    """0 when every golden entry matches the run, 1 with the differences printed, 2 without a readable golden."""
    from reports.golden import compare_with_golden, format_differences, read_golden

    if not golden_path.exists():
        print(f"bench: error: no golden file {golden_path}; make one with --update", file=sys.stderr)
        return 2
    try:
        golden = read_golden(golden_path)
    except ValueError as exc:
        print(f"bench: error: {exc}", file=sys.stderr)
        return 2
    result = compare_with_golden(run_dir, golden)
    if result.summary_line():
        print(result.summary_line())
    if result.differences:
        print(format_differences(result.differences))
        print(f"(golden: {golden_path}, made from commit {golden['provenance'].get('commit')} on "
              f"{golden['provenance'].get('date')}; rerun with --update to accept the new numbers)")
        return 1
    compared = len(golden.get("entries", {})) - len(result.not_compared)
    print(f"golden check passed: {compared} entries of {golden_path} match {run_dir}")
    return 0
