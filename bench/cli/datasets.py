"""`bench datasets describe NAME ...` (how each dataset compares with the real collections) and
`bench datasets validate NAME ...` (whether a dataset measures its prior)."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from bench.cache import GeometryCache
from bench.cli.options import CACHE_DIR_HELP, NO_CACHE_HELP, resolve_jobs
from shapes.catalog import canonical_dataset

_ROWS = (("meshes", "meshes"), ("categories", "categories"), ("GT per mesh, median", "gt_median"),
         ("GT per mesh, range", "gt_range"), ("GT per mesh, quartiles", "gt_quartiles"),
         ("interior GT share (AGD rule)", "interior_gt_share"), ("faces, median", "faces_median"),
         ("faces, range", "faces_range"), ("meshes above 12k faces", "faces_above_12k"),
         ("sliver faces (< 10 deg), median share", "sliver_share_median"),
         ("meshes with > 1 % slivers", "poor_mesh_share"), ("not one genus-0 component", "not_genus0"),
         ("meshes with boundary edges", "with_boundary"), ("meshes with non-manifold edges", "with_nonmanifold_edges"),
         ("pose consistency (0.5 random, 1 aligned)", "pose_consistency"))


def _add_source_options(parser, example: str) -> None:
    """The dataset names and where they come from, as describe and validate take them."""
    parser.add_argument("names", nargs="+", help=f"dataset names (see bench ls), e.g. {example}")
    parser.add_argument("--data-root", default=None, help="folder of a real dataset")
    parser.add_argument("--n-shapes", type=int, default=400, help="synthetic dataset size")
    parser.add_argument("--data-seed", type=int, default=0, help="synthetic generator seed")
    parser.add_argument("--cache-dir", default=None, help=CACHE_DIR_HELP)


def add_parser(subparsers):
    parser = subparsers.add_parser("datasets", help="inspect datasets")
    inner = parser.add_subparsers(dest="datasets_command", required=True)
    describe = inner.add_parser("describe", help="GT, interior-GT, resolution, triangle, topology and pose "
                                                 "statistics beside the real collection's")
    _add_source_options(describe, "synthetic synthetic-v1")
    describe.add_argument("--json", default=None, help="also write the per-mesh statistics to this file")

    validate = inner.add_parser("validate", help="shape-agnostic priors, random and curvature on the tuning split: "
                                                 "paired gaps that show whether a dataset measures its prior")
    _add_source_options(validate, "synthetic-v1 synthetic-v2")
    validate.add_argument("--out", default="runs/validate", help="folder for the maps and validity.json (one "
                                                                  "sub-folder per dataset)")
    validate.add_argument("--jobs", type=int, default=0, help="worker processes (0: one per core)")
    validate.add_argument("--no-cache", action="store_true", help=NO_CACHE_HELP)
    return parser


def run(args) -> int:
    return describe(args) if args.datasets_command == "describe" else validate(args)


def describe(args) -> int:
    from bench.progress import progress
    from shapes.catalog import iter_samples
    from shapes.statistics import REAL_COLLECTION, describe_mesh, per_category, summarise

    cache = GeometryCache(args.cache_dir) if args.cache_dir else GeometryCache()
    summaries, per_mesh = {}, {}
    for ref in args.names:
        name = canonical_dataset(ref)
        samples = iter_samples(name, data_root=args.data_root, n_shapes=args.n_shapes, seed=args.data_seed,
                               cache=cache, progress=progress)
        rows = [describe_mesh(s) for s in samples if len(s.gt_points)]  # one mesh in memory at a time
        if not rows:
            raise ValueError(f"dataset {name!r}: no mesh has ground-truth points")
        summaries[name], per_mesh[name] = summarise(rows), rows
    classes = {name: per_category(rows) for name, rows in per_mesh.items()}
    print(describe_table(summaries, REAL_COLLECTION))
    print()
    print(per_class_table(classes))
    print("\ninterior GT: GT points that are not a local maximum of the average geodesic distance "
          "(shapes/statistics.py); the real collection's figures are this same describe on its 380 SHREC 2007 "
          "meshes with BIM points (shapes/statistics.py).", file=sys.stderr)
    if args.json:
        from dataclasses import asdict

        from shapes.statistics import REAL_PER_CLASS

        Path(args.json).write_text(json.dumps({
            "summaries": summaries, "per_category": classes, "meshes": per_mesh, "real_collection": REAL_COLLECTION,
            "real_per_class": {name: asdict(c) for name, c in REAL_PER_CLASS.items()}}, indent=1))
        print(f"per-mesh statistics: {args.json}", file=sys.stderr)
    return 0


def validate(args) -> int:
    from bench.validate import validate_dataset, validity_table

    cache = None if args.no_cache else (GeometryCache(args.cache_dir) if args.cache_dir else GeometryCache())
    jobs = resolve_jobs(args.jobs)
    reports = []
    for ref in args.names:
        name = canonical_dataset(ref)
        out = Path(args.out) / name
        print(f"{name}: priors, random and curvature on the tuning split -> {out}", file=sys.stderr)
        reports.append(validate_dataset(name, out=out, data_root=args.data_root, n_shapes=args.n_shapes,
                                        data_seed=args.data_seed, jobs=jobs, cache=cache))
    print(validity_table(reports))
    print("\nTuning split only (never test); each method's (t, d) tuned there as bench run tunes it. Flagged when "
          "the paired CI of curvature minus a prior lies below 0 (bench/validate.py). Statistics beside the real "
          f"collection's: bench datasets describe {' '.join(args.names)}", file=sys.stderr)
    return 0


def _cell(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        if value != value:
            return "n/a"
        return f"{value:.0f}" if abs(value) >= 100 else f"{value:.3g}"
    return str(value)


def per_class_table(classes: dict[str, dict[str, dict]]) -> str:
    """Markdown table per real class (`shapes.statistics.REAL_PER_CLASS`, then the datasets'
    categories that stand for none): each dataset's GT per mesh (median), interior GT share and
    median faces for the categories standing for that class, beside the real class's."""
    from shapes.statistics import REAL_PER_CLASS, real_class

    names = list(classes)
    rows: dict[str, dict[str, dict]] = {c: {} for c in REAL_PER_CLASS}
    for name, categories in classes.items():
        for category, stats in categories.items():
            rows.setdefault(real_class(category) or category, {})[name] = stats
    columns = [f"{n}: GT / interior / faces" for n in names] + ["real: GT / interior / faces"]
    lines = ["| class | " + " | ".join(columns) + " |", "|---|" + "---|" * len(columns)]
    for label, mine in rows.items():
        if not mine:
            continue
        cells = [_class_cell(mine.get(n)) for n in names]
        real = REAL_PER_CLASS.get(label)
        real_cell = f"{real.gt_per_mesh} / {real.interior_share:.2f} / {real.median_faces}" if real else "-"
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {real_cell} |")
    return "\n".join(lines)


def _class_cell(stats: dict | None) -> str:
    if stats is None:
        return "-"
    return f"{_cell(stats['gt_median'])} / {_cell(stats['interior_gt_share'])} / {_cell(stats['faces_median'])}"


def describe_table(summaries: dict[str, dict], reference: dict) -> str:
    """Markdown table: one column per dataset, then the real collection's figures (`describe` of
    its 380 meshes with BIM points, `shapes.statistics.REAL_COLLECTION`)."""
    names = list(summaries)
    lines = ["| statistic | " + " | ".join(names) + " | real collection |",
             "|---|" + "---|" * (len(names) + 1)]
    for label, key in _ROWS:
        cells = [_cell(summaries[n].get(key)) for n in names]
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {_cell(reference.get(key))} |")
    return "\n".join(lines)
