"""`bench export RUN_DIR --to FOLDER`: a unit's stored saliency or points as a predictions folder, or the
run's tuning and test meshes as OBJ."""
from __future__ import annotations

from bench.cli import values as V
from bench.cli.options import CACHE_DIR_HELP, NO_CACHE_HELP, geometry_cache


def add_parser(subparsers):
    parser = subparsers.add_parser("export", help="write a unit's stored saliency (or points) as a predictions "
                                                  "folder, or the run's tuning and test meshes as OBJ")
    parser.add_argument("run_dir", help="a run folder of bench run")
    parser.add_argument("--method", default=None, help="the unit's method (not needed with --kind meshes)")
    parser.add_argument("--seed", type=V.nonnegative_int, default=0, help="the unit's seed")
    parser.add_argument("--to", required=True, help="folder to write <mesh id>.npy / .txt / .obj into")
    parser.add_argument("--kind", default="saliency", choices=("saliency", "points", "meshes"),
                        help="meshes: the tuning and test meshes, vertex order kept (what predictions index)")
    parser.add_argument("--cache-dir", default=None, help=CACHE_DIR_HELP)
    parser.add_argument("--no-cache", action="store_true", help=NO_CACHE_HELP)
    return parser


def run(args) -> int:
    from bench.external import PredictionError, export_meshes, export_unit

    if args.kind == "meshes":
        count = export_meshes(args.run_dir, to=args.to, cache=geometry_cache(args))
    elif args.method is None:
        raise PredictionError("--method is needed for --kind saliency or points")
    else:
        count = export_unit(args.run_dir, method=args.method, seed=args.seed, to=args.to, kind=args.kind)
    print(f"{count} files written to {args.to}")
    return 0
