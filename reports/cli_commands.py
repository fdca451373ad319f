"""`bench report RUN_DIR` and `bench check RUN_DIR --golden FILE [--update]`.

The integrator wires `add_report_parsers(subparsers)` into `bench.cli.make_parser()`.
`check` returns 1 and prints the differences on any regression; only `--update` writes the
golden file.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _parse_override(text: str) -> tuple[str, float]:
    try:
        pattern, value = text.rsplit("=", 1)
        return pattern, float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected PATTERN=TOLERANCE, got {text!r}") from None


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 100:
        raise argparse.ArgumentTypeError(f"expected a whole number of faces of at least 100, got {text!r}")
    return value


def cmd_report(args) -> int:
    import time

    from reports.report import write_report

    start = time.perf_counter()
    path = write_report(args.run_dir, cache_dir=args.cache_dir, html=not args.no_html,
                        display_faces=args.display_faces)
    page = None if args.no_html else path.parent / "index.html"
    if args.format == "json":
        print(json.dumps(report_record(args.run_dir, path, page), indent=1, allow_nan=False))
        return 0
    print(f"report: {path} ({time.perf_counter() - start:.1f} s)")
    if page is None:
        return 0
    print(f"page: {page} ({page.stat().st_size / 1e6:.2f} MB, plotly.js beside it)")
    if args.open:
        import webbrowser

        if not webbrowser.open(page.resolve().as_uri()):
            print(f"bench report: no browser found here; open {page} in one", file=sys.stderr)
    return 0


def report_record(run_dir, report: Path, page: Path | None) -> dict:
    """What `bench report --format json` prints: the files written (report.md, the page, each table's
    CSV) and the run's summary (`reports.run_summary.summary_record`, the JSON of summary.json)."""
    from reports.run_summary import run_summary, summary_record

    tables = {p.stem: str(p) for p in sorted(report.parent.glob("*.csv"))}
    return {"report": str(report), "page": str(page) if page else None, "tables": tables,
            **summary_record(run_summary(run_dir))}


def cmd_check(args) -> int:
    from reports.golden import compare_with_golden, format_differences, make_golden, read_golden, write_golden

    run_dir, golden_path = Path(args.run_dir), Path(args.golden)
    if not (run_dir / "run.json").exists() or not (run_dir / "results.csv").exists():
        print(f"bench check: {run_dir} is not a run folder (no run.json / results.csv)", file=sys.stderr)
        return 2
    if args.update:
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
    if not golden_path.exists():
        print(f"bench check: no golden file {golden_path}; make one with --update", file=sys.stderr)
        return 2
    try:
        golden = read_golden(golden_path)
    except ValueError as exc:
        print(f"bench check: {exc}", file=sys.stderr)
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


def add_report_parsers(subparsers) -> None:
    """Add the `report` and `check` subcommands to a `bench` subparsers object."""
    from bench.cli import add_format_option

    report = subparsers.add_parser("report", help="write RUN_DIR/report/: tables, figures, report.md and the "
                                                  "browsable index.html")
    report.add_argument("run_dir", metavar="RUN_DIR")
    add_format_option(report, "what is printed once the report is written: its paths, or JSON for programs (the "
                              "paths, each table's CSV and the run's summary as summary.json holds it)")
    report.add_argument("--cache-dir", default=None,
                        help="geometry cache for rebuilding the meshes of the saliency figure and the mesh browser")
    report.add_argument("--no-html", action="store_true", help="skip index.html (Markdown, LaTeX, CSV and PNG only)")
    report.add_argument("--open", action="store_true", help="open index.html in the default browser when there is one")
    report.add_argument("--display-faces", type=_positive_int, default=None, metavar="N",
                        help="index.html shows test meshes above N faces simplified, for display only (default 3000; "
                             "the page grows about linearly with N)")
    report.set_defaults(func=cmd_report)

    check = subparsers.add_parser("check", help="compare a run's aggregated numbers with a golden file")
    check.add_argument("run_dir", metavar="RUN_DIR")
    check.add_argument("--golden", required=True, metavar="FILE", help="golden JSON file")
    check.add_argument("--update", action="store_true",
                       help="rewrite the golden file from RUN_DIR (the only way it is written)")
    check.add_argument("--tol-deterministic", type=float, default=None,
                       help="with --update: tolerance of deterministic methods' metrics (default 1e-9)")
    check.add_argument("--tol-learned", type=float, default=None,
                       help="with --update: tolerance of trained learned methods' metrics, compared on the "
                            "golden's float kernels only (default 1e-9)")
    check.add_argument("--tol", action="append", type=_parse_override, metavar="PATTERN=TOL",
                       help="with --update: per-entry override, fnmatch pattern (repeatable), e.g. 'msg/*=1e-6'")
    check.set_defaults(func=cmd_check)
