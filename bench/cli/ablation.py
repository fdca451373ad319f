"""`bench ablation`: the SchellingFormer ablation grid (paper Table 2), run as `bench run` runs methods."""
from __future__ import annotations

from bench.cli import run as run_command
from bench.cli.options import add_run_options
from methods.ablations import ablation_methods


def add_parser(subparsers):
    parser = subparsers.add_parser("ablation", help="run the SchellingFormer ablation grid (paper Table 2) into "
                                                    "one folder")
    add_run_options(parser)
    parser.set_defaults(out="runs/ablation")
    return parser


def run(args) -> int:
    args.methods = ",".join(ablation_methods())
    return run_command.run(args)
