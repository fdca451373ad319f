"""What several subcommands share: the run options (dataset, split, tuning, metric, method
options), the worker, cache and executor options, --format, and what parsed options become: a
`RunConfig`, a geometry cache, a job count and an executor."""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import cast

from bench.cache import GeometryCache
from bench.cli import values as V
from methods.registry import LEARNING_PROFILES, check_method_options, resolve_method_list
from shapes.catalog import canonical_dataset
from shapes.perturb import DEFAULT_KINDS, KINDS

DEFAULT_OUT = "runs/latest"


_LOUDNESS = {"level": 0}  # -1: -q, 0: default, 1: -v (set_verbosity)


def add_verbosity_options(parser: argparse.ArgumentParser, *, default=False) -> None:
    """-q/--quiet and -v/--verbose (on `bench` and on each subcommand: `bench -q run` = `bench run -q`)."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("-q", "--quiet", action="store_true", default=default,
                       help="print only results, warnings and errors: no log lines, no progress")
    group.add_argument("-v", "--verbose", action="store_true", default=default,
                       help="also print each Python warning in full, with its source, every time it occurs")


def set_verbosity(args: argparse.Namespace):
    """Apply -q/-v for one command: the log level of `log_to_stderr`, progress off (also in
    workers) with -q, and Python's own warning rendering, every time, with -v. Returns the
    function that undoes it (a test may run several commands in one process)."""
    import os
    import warnings

    quiet, verbose = getattr(args, "quiet", False), getattr(args, "verbose", False)
    before = (_LOUDNESS["level"], os.environ.get("SCHELLING_PROGRESS"), warnings.showwarning,
              list(warnings.filters))
    _LOUDNESS["level"] = -1 if quiet else (1 if verbose else 0)
    if quiet:
        os.environ["SCHELLING_PROGRESS"] = "0"
    if verbose:
        warnings.showwarning = warnings._showwarning_orig  # type: ignore[attr-defined]
        warnings.simplefilter("always")

    def undo() -> None:
        _LOUDNESS["level"] = before[0]
        if before[1] is None:
            os.environ.pop("SCHELLING_PROGRESS", None)
        else:
            os.environ["SCHELLING_PROGRESS"] = before[1]
        warnings.showwarning = before[2]
        cast(list, warnings.filters)[:] = before[3]

    return undo


def log_to_stderr(message: str) -> None:
    """The log of long commands: stderr, so stdout holds only the command's result (silent with -q)."""
    if _LOUDNESS["level"] >= 0:
        print(message, file=sys.stderr)


def installed_version() -> str:
    from importlib import metadata

    try:
        return metadata.version("schelling-bench")
    except metadata.PackageNotFoundError:  # run from a source tree that is not installed
        return "not installed"


def parse_method_options(items: list[str]) -> dict:
    """--option METHOD.KEY=VALUE (VALUE parsed as JSON when it can be)."""
    out: dict = {}
    for item in items or []:
        try:
            target, value = item.split("=", 1)
            method, key = target.split(".", 1)
        except ValueError:
            raise V.UsageError(f"--option expects METHOD.KEY=VALUE, got {item!r}") from None
        try:
            parsed = json.loads(value)
        except json.JSONDecodeError:
            parsed = value
        out.setdefault(method, {})[key] = parsed
    return out


def build_config(args):
    """The `RunConfig` of the run options (`add_run_options`), every method option checked."""
    from bench.config import RunConfig
    from bench.mesh_evaluator import EvalParams

    if not 0.0 < args.tuning_fraction < 1.0:
        raise V.UsageError(f"--tuning-fraction must be strictly between 0 and 1, got {args.tuning_fraction:g}")
    eval_params = EvalParams(tolerance=args.tolerance, normalize=args.normalize, geodesic=args.geodesic,
                             extend_grid=not args.no_grid_extension,
                             **({"top_percents": args.t_grid} if args.t_grid else {}),
                             **({"separations": args.d_grid} if args.d_grid else {}))
    methods = tuple(resolve_method_list(args.methods)) if getattr(args, "methods", None) else ()
    for ref in methods:
        if "[" in ref:  # a variant's options get the checks of --option
            check_method_options(ref, {})
    options = parse_method_options(args.option)
    for ref, method_opts in options.items():
        check_method_options(ref, method_opts)
    calibration = None
    if getattr(args, "calibration", None):
        from bench.calibrate import load_calibration

        calibration = load_calibration(args.calibration, args.profile, args.calibration_choice)
    return RunConfig(methods=methods, dataset=canonical_dataset(args.dataset), calibration=calibration,
                     data_root=str(Path(args.data_root).resolve()) if args.data_root else None,
                     n_shapes=args.n_shapes, data_seed=args.data_seed, split_seed=args.split_seed,
                     tuning_fraction=args.tuning_fraction, seeds=tuple(args.seed), profile=args.profile,
                     device=args.device, limit=args.limit,
                     method_options=options, eval=eval_params)


def resolve_jobs(requested: int) -> int:
    """--jobs: the number asked for, or with 0 one per core up to 4."""
    return requested if requested > 0 else max(1, min(4, os.cpu_count() or 1))


def geometry_cache(args) -> GeometryCache:
    """The cache of --cache-dir and --no-cache."""
    return GeometryCache(args.cache_dir, enabled=not args.no_cache) if args.cache_dir else GeometryCache(
        enabled=not args.no_cache)


def cache_and_jobs(args) -> tuple[GeometryCache, int]:
    return geometry_cache(args), resolve_jobs(args.jobs)


def executor_scope(args, jobs: int):
    """The executor every parallel map of the command goes through (`bench.executors`), as a context."""
    from bench.executors import make_executor, using

    return using(make_executor(args.executor, address=args.ray_address, jobs=jobs,
                               gpus_per_unit=args.gpus_per_unit))


NO_CACHE_HELP = "compute shapes and geometry afresh instead of reading the geometry cache"
CACHE_DIR_HELP = "geometry cache folder (default ~/.cache/schelling-bench)"


def add_run_options(run: argparse.ArgumentParser, *, executor: bool = True) -> None:
    run.add_argument("--dataset", default="synthetic",
                     help="dataset name (bench ls); synthetic = synthetic-v3; variants as synthetic[gt=rules]")
    run.add_argument("--data-root", default=None, help="folder of the real dataset")
    run.add_argument("--out", default=DEFAULT_OUT, help="run folder (rerun the same command to resume)")
    run.add_argument("--seed", default=(0,), type=V.seed_list, help="method seed(s), comma-separated")
    run.add_argument("--split-seed", type=V.nonnegative_int, default=0,
                     help="seed of the stratified train/test split and of the tuning split drawn from train")
    run.add_argument("--tuning-fraction", type=float, default=0.15,
                     help="share of train held out as the tuning split (checkpoints and t, d of every method)")
    run.add_argument("--n-shapes", type=V.positive_int, default=400, help="synthetic dataset size")
    run.add_argument("--data-seed", type=V.nonnegative_int, default=0, help="synthetic generator seed")
    run.add_argument("--limit", type=V.positive_int, default=None, help="at most N meshes per split (smoke runs)")
    run.add_argument("--profile", default="quick", choices=LEARNING_PROFILES,
                     help="training profile of learned methods (default: %(default)s)")
    run.add_argument("--device", default="auto", help="auto, cpu or cuda")
    run.add_argument("--jobs", type=V.nonnegative_int, default=0,
                     help="worker processes for per-mesh work (0: one per core)")
    run.add_argument("--tolerance", type=V.positive, default=0.05, help="matching tolerance r (normalised)")
    run.add_argument("--normalize", default="sqrt_area", choices=("sqrt_area", "diameter"),
                     help="what the tolerance and d are fractions of: sqrt(surface area), or the geodesic diameter")
    run.add_argument("--geodesic", default="heat", choices=("heat", "steiner", "exact"),
                     help="geodesic solver: the heat method (guarded, docs/geodesics.md), Steiner-graph or exact")
    run.add_argument("--t-grid", type=V.percent_list, default=None, help="candidate percentages, comma-separated")
    run.add_argument("--d-grid", type=V.positive_list, default=None, help="separations (normalised), comma-separated")
    run.add_argument("--no-grid-extension", action="store_true",
                     help="tune on the (t, d) grid as given (default: an axis whose edge is chosen grows outward "
                          "by x1.5 steps up to t 50%%, d 0.5, and is tuned again)")
    run.add_argument("--option", action="append", help="METHOD.KEY=VALUE method option (repeatable)")
    run.add_argument("--calibration", default=None,
                     help="calibration.json of bench calibrate: its loss options for every learned method of "
                          "each loss (default: the built-in ones, chosen on the synthetic default)")
    run.add_argument("--calibration-choice", default="per-loss", choices=("per-loss", "per-network"),
                     help="with --calibration: every network of a loss at the loss's shared cell (the "
                          "like-for-like rows), or each network at its own best cell (default: %(default)s)")
    run.add_argument("--cache-dir", default=None, help="geometry cache folder (default ~/.cache/schelling-bench)")
    run.add_argument("--no-cache", action="store_true", help=NO_CACHE_HELP)
    if executor:
        add_executor_options(run)


def add_worker_options(parser: argparse.ArgumentParser) -> None:
    """--jobs, --cache-dir, --no-cache and the executor options of the commands that rework a finished run."""
    parser.add_argument("--jobs", type=V.nonnegative_int, default=0, help="worker processes (0: one per core)")
    parser.add_argument("--cache-dir", default=None, help="geometry cache folder (default ~/.cache/schelling-bench)")
    parser.add_argument("--no-cache", action="store_true", help=NO_CACHE_HELP)
    add_executor_options(parser)


def add_executor_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--executor", default="local", choices=("local", "ray"),
                        help="where the work runs: local processes, or Ray tasks (pip install '.[distributed]')")
    parser.add_argument("--ray-address", default=None,
                        help="with --executor ray: a cluster to join ('auto', 'ray://host:10001'); default: "
                             "start a local Ray instance with --jobs CPUs")
    parser.add_argument("--gpus-per-unit", type=V.positive, default=1.0,
                        help="with --executor ray and --device cuda: GPUs each learned unit asks for")


def add_perturb_options(parser: argparse.ArgumentParser, *, default: str | None) -> None:
    kinds = "; ".join(f"{k} {'/'.join(f'{v:g}' for v in levels)} ({what})" for k, (levels, what) in KINDS.items())
    parser.add_argument("--perturb", default=default, type=V.perturbation_list,
                        help=f"perturbations, comma-separated: a kind (all its levels) or kind@level "
                             f"(default for bench robustness: {','.join(DEFAULT_KINDS)}). Kinds and levels: {kinds}")
    parser.add_argument("--perturb-seed", type=V.nonnegative_int, default=0, help="seed of the random perturbations")


def add_format_option(parser: argparse.ArgumentParser, what: str) -> None:
    """--format markdown|json: what the command prints on stdout (logs and progress go to stderr)."""
    parser.add_argument("--format", choices=("markdown", "json"), default="markdown",
                        help=f"{what} (default: %(default)s)")
