"""`bench report RUN_DIR`: RUN_DIR/report/ (tables, figures, report.md and index.html) written from the
stored run."""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from bench.cli import values as V
from bench.cli.options import add_format_option


def add_parser(subparsers):
    parser = subparsers.add_parser("report", help="write RUN_DIR/report/: tables, figures, report.md and the "
                                                  "browsable index.html")
    parser.add_argument("run_dir", metavar="RUN_DIR", help="a run folder (bench run, evaluate, robustness)")
    add_format_option(parser, "what is printed once the report is written: its paths, or JSON for programs (the "
                              "paths, each table's CSV and the run's summary as summary.json holds it)")
    parser.add_argument("--cache-dir", default=None,
                        help="geometry cache for rebuilding the meshes of the saliency figure and the mesh browser")
    parser.add_argument("--no-html", action="store_true", help="skip index.html (Markdown, LaTeX, CSV and PNG "
                                                                "only)")
    parser.add_argument("--open", action="store_true", help="open index.html in the default browser when there "
                                                             "is one")
    parser.add_argument("--display-faces", type=V.face_count, default=None, metavar="N",
                        help="index.html shows test meshes above N faces simplified, for display only (default "
                             "3000; the page grows about linearly with N)")
    return parser


def run(args) -> int:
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
