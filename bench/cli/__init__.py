"""The `bench` command line: one module per subcommand, the options they share in `options`.

    bench ls
    bench run --methods random,curvature --dataset synthetic --out runs/demo --seed 0
    bench predict MESH_FILE --method curvature [--json]
    bench robustness RUN_DIR [--perturb noise,decimate@0.5,...]
    torchrun --nproc-per-node N -m bench train --methods schellingformer --profile paper --out RUN

Each subcommand module has `add_parser(subparsers)`, which declares its arguments, and
`run(args) -> int`, the command. The CLI is the top of the layers: it may import `reports`,
and nothing imports it.
"""
from __future__ import annotations

import argparse
import sys

from bench import warning_lines
from bench.cli import (
    ablation,
    calibrate,
    check,
    datasets,
    evaluate,
    export,
    ls,
    predict,
    profile,
    report,
    rescore,
    robustness,
    run,
    train,
)
from bench.cli.options import add_verbosity_options, installed_version, set_verbosity
from bench.cli.values import OneLineParser
from geometry.io import MeshLoadError
from methods.registry import UnknownMethodError
from shapes.errors import DatasetError

# in the order of `bench --help`
SUBCOMMANDS = (ls, run, train, calibrate, robustness, rescore, ablation, profile, report, check, datasets,
               evaluate, export, predict)


def make_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="bench", description="Schelling point detection benchmark suite")
    parser.add_argument("--version", action="version", version=f"bench (schelling-bench) {installed_version()}")
    add_verbosity_options(parser)
    subparsers = parser.add_subparsers(dest="command", required=True)
    for command in SUBCOMMANDS:
        sub = command.add_parser(subparsers)
        add_verbosity_options(sub, default=argparse.SUPPRESS)  # keeps a value given before the subcommand
        sub.set_defaults(func=command.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    from concurrent.futures.process import BrokenProcessPool

    from bench.executors import ExecutorError
    from bench.runner import UnitFailed

    args = make_parser().parse_args(argv)
    undo_verbosity = set_verbosity(args)
    try:
        return args.func(args)
    except (MeshLoadError, DatasetError, UnknownMethodError, ValueError, ExecutorError) as exc:
        print(f"bench: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a folder that cannot be written, a file that is missing or is a folder
        where = exc.filename if exc.filename is not None else "bench"
        print(f"bench: error: {where}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except FloatingPointError as exc:  # a diverged training: finished units are kept
        print(f"bench: error: {exc}; finished units are kept", file=sys.stderr)
        return 1
    except UnitFailed as exc:  # a unit raised: the others are finished and kept
        print(f"bench: error: {exc}", file=sys.stderr)
        return 1
    except BrokenProcessPool:  # a worker killed from outside, most often by the kernel's out-of-memory killer
        print("bench: error: a worker process died (killed, or out of memory: see dmesg); finished units and "
              "stored maps are kept: rerun the same command to resume (with fewer --jobs if memory ran out)",
              file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("bench: interrupted; finished units are kept: rerun the same command to resume", file=sys.stderr)
        return 130
    finally:
        undo_verbosity()


def entry() -> None:
    """The console command: warnings as one line each (`bench.warning_lines`), then `main`."""
    warning_lines.install()
    sys.exit(main())
