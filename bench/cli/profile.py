"""`bench profile`: each stage's time per method against mesh size."""
from __future__ import annotations

from pathlib import Path

from bench.cli import values as V
from bench.cli.options import log_to_stderr
from methods.registry import LEARNING_PROFILES, resolve_method_list


def add_parser(subparsers):
    parser = subparsers.add_parser("profile", help="time each stage per method against mesh size")
    parser.add_argument("--methods", default="all", help="'all' or a comma-separated list of methods to time")
    parser.add_argument("--out", default="runs/profile", help="folder for profile.json, profile.md and the figure")
    parser.add_argument("--sizes", default=(3, 4, 5), type=V.list_of(V.nonnegative_int),
                        help="icosphere subdivisions (faces = 20 * 4**s)")
    parser.add_argument("--meshes", default="real-size,needle-scan,capsule-56k", type=V.poor_mesh_list,
                        help="real-like poor-triangle meshes to add (comma-separated, or 'none'): "
                             "real-size (56k faces), needle-scan (slivers), capsule-56k (fails the heat guard), "
                             "uv-capsule, anisotropic-cad")
    parser.add_argument("--repeats", type=V.positive_int, default=3,
                        help="timed repetitions per stage (the median is reported)")
    parser.add_argument("--train-meshes", type=V.positive_int, default=2, help="meshes per timed training epoch")
    parser.add_argument("--profile", default="tiny", choices=LEARNING_PROFILES,
                        help="training profile of learned methods (default: %(default)s)")
    parser.add_argument("--device", default="cpu", help="cpu, cuda or auto for the learned methods")
    return parser


def run(args) -> int:
    from bench.profile import run_profile

    path = run_profile(resolve_method_list(args.methods), out=Path(args.out), subdivisions=tuple(args.sizes),
                       poor_meshes=tuple(args.meshes), repeats=args.repeats, train_meshes=args.train_meshes,
                       profile=args.profile, device=args.device, log=log_to_stderr)
    print(path.read_text())
    print(f"table and plot: {Path(args.out)}/profile.{{md,csv,json,png}}")
    return 0
