"""The `bench` command line: ls, run, predict.

    bench ls
    bench run --methods random,curvature --dataset synthetic --out runs/demo --seed 0
    bench predict MESH_FILE --method curvature [--json]
    bench robustness RUN_DIR [--perturb noise,decimate@0.5,...]
    torchrun --nproc-per-node N -m bench train --methods schellingformer --profile paper --out RUN
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from bench import cli_validation as V
from bench.api import DEFAULT_MIN_SEPARATION, DEFAULT_TOP_PERCENT
from methods.registry import LEARNING_PROFILES

DEFAULT_OUT = "runs/latest"


def _parse_options(items: list[str]) -> dict:
    """--option METHOD.KEY=VALUE (VALUE parsed as JSON when it can be)."""
    out: dict = {}
    for item in items or []:
        try:
            target, value = item.split("=", 1)
            method, key = target.split(".", 1)
        except ValueError:
            raise SystemExit(f"bench: --option expects METHOD.KEY=VALUE, got {item!r}") from None
        try:
            parsed = json.loads(value)
        except json.JSONDecodeError:
            parsed = value
        out.setdefault(method, {})[key] = parsed
    return out


def cmd_ls(args) -> int:
    from dataclasses import asdict

    from methods.registry import REGISTRY
    from shapes.catalog import DATASETS

    if args.format == "json":
        print(json.dumps({"methods": [asdict(spec) for spec in REGISTRY.values()],
                          "datasets": [asdict(spec) for spec in DATASETS.values()]}, indent=1))
        return 0
    width = max(len(name) for name in [*REGISTRY, *DATASETS]) + 1
    print("methods:")
    for spec in REGISTRY.values():
        tags = ("learned" if spec.learned else "classical") + ("" if spec.in_all else ", not in 'all'")
        print(f"  {spec.name:<{width}} {spec.description} [{tags}]")
    print("datasets:")
    for spec in DATASETS.values():
        print(f"  {spec.name:<{width}} {spec.description}")
    return 0


def build_config(args):
    from bench.config import RunConfig
    from bench.evaluate import EvalParams
    from methods.registry import check_method_options, resolve_method_list
    from shapes.catalog import canonical_dataset

    if not 0.0 < args.tuning_fraction < 1.0:
        raise SystemExit(f"bench: --tuning-fraction must be strictly between 0 and 1, got {args.tuning_fraction:g}")
    eval_params = EvalParams(tolerance=args.tolerance, normalize=args.normalize, geodesic=args.geodesic,
                             extend_grid=not args.no_grid_extension,
                             **({"top_percents": args.t_grid} if args.t_grid else {}),
                             **({"separations": args.d_grid} if args.d_grid else {}))
    methods = tuple(resolve_method_list(args.methods)) if getattr(args, "methods", None) else ()
    for ref in methods:
        if "[" in ref:  # a variant's options get the checks of --option
            check_method_options(ref, {})
    options = _parse_options(args.option)
    for ref, method_opts in options.items():
        check_method_options(ref, method_opts)
    calibration = None
    if getattr(args, "calibration", None):
        from bench.calibrate import load_calibration

        calibration = load_calibration(args.calibration, args.profile)
    return RunConfig(methods=methods, dataset=canonical_dataset(args.dataset), calibration=calibration,
                     data_root=str(Path(args.data_root).resolve()) if args.data_root else None,
                     n_shapes=args.n_shapes, data_seed=args.data_seed, split_seed=args.split_seed,
                     tuning_fraction=args.tuning_fraction, seeds=tuple(args.seed), profile=args.profile, device=args.device, limit=args.limit,
                     method_options=options, eval=eval_params)


def _cache(args):
    from bench.cache import GeometryCache

    return GeometryCache(args.cache_dir, enabled=not args.no_cache) if args.cache_dir else GeometryCache(
        enabled=not args.no_cache)


def _cache_and_jobs(args):
    import os

    return _cache(args), (args.jobs if args.jobs > 0 else max(1, min(4, os.cpu_count() or 1)))


def _executor(args, jobs: int):
    """The executor every parallel map of the command goes through (`bench.executors`)."""
    from bench.executors import make_executor, using

    return using(make_executor(args.executor, address=args.ray_address, jobs=jobs,
                               gpus_per_unit=args.gpus_per_unit))


def cmd_run(args) -> int:
    from bench.runner import run
    from bench.store import RunStore
    from reports.run_summary import run_summary, summary_markdown, summary_record, write_summary

    config = build_config(args)
    perturbations = getattr(args, "perturb", None)
    cache, jobs = _cache_and_jobs(args)
    with _executor(args, jobs):
        results = run(config, args.out, jobs=jobs, cache=cache, log=lambda m: print(m, file=sys.stderr))
        if perturbations:
            from bench.robustness import run_robustness

            results = run_robustness(args.out, perturbations, seed=args.perturb_seed, jobs=jobs, cache=cache,
                                     log=lambda m: print(m, file=sys.stderr))
    summary = run_summary(args.out)
    summary_file = write_summary(summary)
    if getattr(args, "format", "markdown") == "json":  # bench ablation shares this command without the option
        print(json.dumps(summary_record(summary), indent=1, allow_nan=False))
        return 0
    print(f"\n## {summary.data.dataset} test split: {Path(args.out)}\n")
    print(summary_markdown(summary))
    print(f"\nper-mesh rows: {results}\nsummary: {summary_file}\nrun record: {RunStore(args.out).record_path}")
    return 0


def cmd_train(args) -> int:
    from dataclasses import replace

    from bench.train import train_units
    from methods.registry import get_spec

    config = build_config(args)
    if args.methods.strip() == "all":  # every learned method of 'all'
        config = replace(config, methods=tuple(m for m in config.methods if get_spec(m).learned))
    cache, jobs = _cache_and_jobs(args)
    train_units(config, args.out, jobs=jobs, cache=cache, log=lambda m: print(m, file=sys.stderr))
    return 0


def cmd_calibrate(args) -> int:
    from dataclasses import replace

    from bench.calibrate import calibrate, learned_methods, markdown_table
    from methods.registry import get_spec

    if args.calibration:
        raise SystemExit("bench: error: --calibration: bench calibrate makes a calibration, it takes none")
    config = build_config(args)
    config = replace(config, methods=tuple(learned_methods()) if args.methods.strip() == "all" else config.methods)
    for name in config.methods:
        if not get_spec(name).learned:
            raise SystemExit(f"bench: error: --methods: {name!r} is not a learned method (bench ls)")
    cache, jobs = _cache_and_jobs(args)
    with _executor(args, jobs):
        record = calibrate(config, args.out, steps=args.steps, jobs=jobs, cache=cache,
                           log=lambda m: print(m, file=sys.stderr))
    print(markdown_table(record))
    print(f"\nchosen: {json.dumps(record['chosen'])}\ncalibration: {Path(args.out) / 'calibration.json'} "
          f"(bench run --calibration FILE applies it)")
    return 0


def cmd_robustness(args) -> int:
    from bench.robustness import run_robustness
    from bench.summary import load_results
    from reports.robustness import summary_table

    perturbations = args.perturb
    cache, jobs = _cache_and_jobs(args)
    with _executor(args, jobs):
        results = run_robustness(args.run_dir, perturbations, seed=args.perturb_seed, jobs=jobs, cache=cache,
                                 log=lambda m: print(m, file=sys.stderr))
    print(f"\n## robustness: {Path(args.run_dir)}\n")
    print(summary_table(load_results(results)).to_markdown())
    print(f"\nper-mesh rows: {results}\nfigures and tables: bench report {args.run_dir}")
    return 0


def cmd_rescore(args) -> int:
    from bench.rescore import rescore_run
    from reports.run_summary import run_summary, write_summary

    cache, jobs = _cache_and_jobs(args)
    with _executor(args, jobs):
        results, done, kept = rescore_run(args.run_dir, jobs=jobs, cache=cache,
                                          log=lambda m: print(m, file=sys.stderr))
    write_summary(run_summary(args.run_dir))  # summary.json follows the rescored rows
    print(f"rescored {len(done)} unit(s) from stored maps and points: {results}")
    for line in kept:
        print(f"kept as it was: {line}")
    return 0


def cmd_evaluate(args) -> int:
    from bench.external import PredictionError, evaluate_predictions
    from bench.store import RunStore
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
    cache, jobs = _cache_and_jobs(args)
    with _executor(args, jobs):
        results = evaluate_predictions(args.predictions, name=args.name, kind=args.kind, out=args.out,
                                       config=config, jobs=jobs, cache=cache, log=lambda m: print(m, file=sys.stderr))
    summary = run_summary(args.out)
    write_summary(summary)  # summary.json follows the rows it summarises
    print(summary_markdown(summary))
    return 0


def cmd_export(args) -> int:
    from bench.external import PredictionError, export_meshes, export_unit

    if args.kind == "meshes":
        count = export_meshes(args.run_dir, to=args.to, cache=_cache(args))
    elif args.method is None:
        raise PredictionError("bench export: --method is needed for --kind saliency or points")
    else:
        count = export_unit(args.run_dir, method=args.method, seed=args.seed, to=args.to, kind=args.kind)
    print(f"{count} files written to {args.to}")
    return 0


def cmd_predict(args) -> int:
    from bench.api import predict

    prediction = predict(args.method, args.mesh, seed=args.seed, run=args.run, checkpoint=args.checkpoint,
                         top_percent=args.top_percent, min_separation=args.min_separation, device=args.device)
    p = prediction
    result = {"mesh": str(args.mesh), "method": args.method, "n_vertices": int(len(p.saliency)),
              "n_vertices_after_repair": p.mesh.n_vertices, "repairs": p.repairs,
              "vertex_ids": "the file's (0-based, in file order)",
              "top_percent": p.top_percent, "min_separation": p.min_separation,
              "geodesic": p.geodesic, "normalize": p.normalize,
              "points": [{"vertex": int(v), "xyz": [float(c) for c in xyz], "saliency": float(p.saliency[v])}
                         for v, xyz in zip(p.points, p.xyz)]}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        unit = "sqrt(area)" if p.normalize == "sqrt_area" else p.normalize
        print(f"{args.mesh}: {len(p.points)} Schelling points by {args.method} "
              f"(t={p.top_percent:g}%, d={p.min_separation:g} {unit}); vertex ids of the file"
              + (f" (repaired on load: {', '.join(f'{v} {k}' for k, v in p.repairs.items())})" if p.repairs else ""))
        print(f"{'vertex':>8}  {'x':>10} {'y':>10} {'z':>10}")
        for point in result["points"]:
            x, y, z = point["xyz"]
            print(f"{point['vertex']:>8}  {x:>10.4f} {y:>10.4f} {z:>10.4f}")
    return 0


def cmd_ablation(args) -> int:
    from methods.ablations import ablation_methods

    args.methods = ",".join(ablation_methods())
    return cmd_run(args)


def cmd_profile(args) -> int:
    from bench.profile import run_profile
    from methods.registry import resolve_method_list

    path = run_profile(resolve_method_list(args.methods), out=Path(args.out), subdivisions=tuple(args.sizes),
                       poor_meshes=tuple(args.meshes), repeats=args.repeats, train_meshes=args.train_meshes, profile=args.profile, device=args.device,
                       log=lambda m: print(m, file=sys.stderr))
    print(path.read_text())
    print(f"table and plot: {Path(args.out)}/profile.{{md,csv,json,png}}")
    return 0


def add_run_options(run: argparse.ArgumentParser, *, executor: bool = True) -> None:
    run.add_argument("--dataset", default="synthetic",
                     help="dataset name (bench ls); synthetic = synthetic-v2; variants as synthetic[pose=random]")
    run.add_argument("--data-root", default=None, help="folder of the real dataset")
    run.add_argument("--out", default=DEFAULT_OUT, help="run folder (rerun the same command to resume)")
    run.add_argument("--seed", default=(0,), type=V.seed_list, help="method seed(s), comma-separated")
    run.add_argument("--split-seed", type=V.nonnegative_int, default=0)
    run.add_argument("--tuning-fraction", type=float, default=0.15,
                     help="share of train held out as the tuning split (checkpoints and t, d of every method)")
    run.add_argument("--n-shapes", type=V.positive_int, default=400, help="synthetic dataset size")
    run.add_argument("--data-seed", type=V.nonnegative_int, default=0, help="synthetic generator seed")
    run.add_argument("--limit", type=V.positive_int, default=None, help="at most N meshes per split (smoke runs)")
    run.add_argument("--profile", default="quick", choices=LEARNING_PROFILES,
                     help="training profile of learned methods (default: %(default)s)")
    run.add_argument("--device", default="auto", help="auto, cpu or cuda")
    run.add_argument("--jobs", type=V.nonnegative_int, default=0, help="worker processes for per-mesh work (0: one per core)")
    run.add_argument("--tolerance", type=V.positive, default=0.05, help="matching tolerance r (normalised)")
    run.add_argument("--normalize", default="sqrt_area", choices=("sqrt_area", "diameter"))
    run.add_argument("--geodesic", default="heat", choices=("heat", "steiner", "exact"))
    run.add_argument("--t-grid", type=V.percent_list, default=None, help="candidate percentages, comma-separated")
    run.add_argument("--d-grid", type=V.positive_list, default=None, help="separations (normalised), comma-separated")
    run.add_argument("--no-grid-extension", action="store_true",
                     help="tune on the (t, d) grid as given (default: an axis whose edge is chosen grows outward "
                          "by x1.5 steps up to t 50%%, d 0.5, and is tuned again)")
    run.add_argument("--option", action="append", help="METHOD.KEY=VALUE method option (repeatable)")
    run.add_argument("--calibration", default=None,
                     help="calibration.json of bench calibrate: its loss options for every learned method of "
                          "each loss (default: the built-in ones, chosen on the synthetic default)")
    run.add_argument("--cache-dir", default=None, help="geometry cache folder (default ~/.cache/schelling-bench)")
    run.add_argument("--no-cache", action="store_true")
    if executor:
        add_executor_options(run)


def add_executor_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--executor", default="local", choices=("local", "ray"),
                        help="where the work runs: local processes, or Ray tasks (pip install '.[distributed]')")
    parser.add_argument("--ray-address", default=None,
                        help="with --executor ray: a cluster to join ('auto', 'ray://host:10001'); default: "
                             "start a local Ray instance with --jobs CPUs")
    parser.add_argument("--gpus-per-unit", type=V.positive, default=1.0,
                        help="with --executor ray and --device cuda: GPUs each learned unit asks for")


def add_perturb_options(parser: argparse.ArgumentParser, *, default: str | None) -> None:
    from shapes.perturb import DEFAULT_KINDS, KINDS

    kinds = "; ".join(f"{k} {'/'.join(f'{v:g}' for v in levels)} ({what})" for k, (levels, what) in KINDS.items())
    parser.add_argument("--perturb", default=default, type=V.perturbation_list,
                        help=f"perturbations, comma-separated: a kind (all its levels) or kind@level "
                             f"(default for bench robustness: {','.join(DEFAULT_KINDS)}). Kinds and levels: {kinds}")
    parser.add_argument("--perturb-seed", type=V.nonnegative_int, default=0, help="seed of the random perturbations")


def add_format_option(parser: argparse.ArgumentParser, what: str) -> None:
    """--format markdown|json: what the command prints on stdout (logs and progress go to stderr)."""
    parser.add_argument("--format", choices=("markdown", "json"), default="markdown",
                        help=f"{what} (default: %(default)s)")


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("schelling-bench")
    except metadata.PackageNotFoundError:  # run from a source tree that is not installed
        return "not installed"


def make_parser() -> argparse.ArgumentParser:
    parser = V.OneLineParser(prog="bench", description="Schelling point detection benchmark suite")
    parser.add_argument("--version", action="version", version=f"bench (schelling-bench) {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)

    ls = sub.add_parser("ls", help="list methods and datasets")
    add_format_option(ls, "the listing: one line per method and dataset, or JSON for programs (every registry "
                          "field)")
    ls.set_defaults(func=cmd_ls)

    run = sub.add_parser("run", help="run methods on a dataset and print the results table")
    run.add_argument("--methods", default="all", help="'all' or a comma-separated list (see bench ls); "
                     "variants as name[key=value,...]")
    add_run_options(run)
    add_perturb_options(run, default=None)
    add_format_option(run, "the summary printed at the end: Markdown tables, or the JSON of RUN_DIR/summary.json "
                           "(per method: mean, CI and n of each metric, seeds, chosen t and d; the paired "
                           "differences)")
    run.set_defaults(func=cmd_run)

    train = sub.add_parser("train", help="train learned units into a run folder, data-parallel under torchrun "
                                         "(gloo on CPU, nccl on CUDA); bench run then predicts and evaluates them")
    train.add_argument("--methods", required=True, help="learned method(s), comma-separated (see bench ls), or "
                                                         "'all' for the learned methods of 'all'")
    add_run_options(train, executor=False)
    train.set_defaults(func=cmd_train)

    calib = sub.add_parser("calibrate", help="choose the learned methods' loss options (scale, pos_weight, BCE "
                                             "dilation) per loss on the tuning split, the same short budget "
                                             "for every network (resumable)")
    calib.add_argument("--methods", default="all", help="learned methods, comma-separated, or 'all' (its learned ones)")
    calib.add_argument("--steps", type=V.positive_int, default=300, help="optimizer steps per network and cell")
    add_run_options(calib)
    calib.set_defaults(func=cmd_calibrate, out="runs/calibrate")

    robust = sub.add_parser("robustness", help="score a finished run's units on perturbed copies of its test "
                                               "meshes (no refitting, no retuning; resumable)")
    robust.add_argument("run_dir", help="folder of a finished bench run")
    add_perturb_options(robust, default="all")
    robust.add_argument("--jobs", type=V.nonnegative_int, default=0, help="worker processes (0: one per core)")
    robust.add_argument("--cache-dir", default=None, help="geometry cache folder (default ~/.cache/schelling-bench)")
    robust.add_argument("--no-cache", action="store_true")
    add_executor_options(robust)
    robust.set_defaults(func=cmd_robustness)

    rescore = sub.add_parser("rescore", help="recompute every finished unit's rows from its stored maps (or "
                                             "points) with the current metrics: no method runs, nothing is retuned")
    rescore.add_argument("run_dir", help="folder of a finished bench run")
    rescore.add_argument("--jobs", type=V.nonnegative_int, default=0, help="worker processes (0: one per core)")
    rescore.add_argument("--cache-dir", default=None, help="geometry cache folder (default ~/.cache/schelling-bench)")
    rescore.add_argument("--no-cache", action="store_true")
    add_executor_options(rescore)
    rescore.set_defaults(func=cmd_rescore)

    ablation = sub.add_parser("ablation", help="run the SchellingFormer ablation grid (paper Table 2) into one folder")
    add_run_options(ablation)
    ablation.set_defaults(func=cmd_ablation, out="runs/ablation")

    prof = sub.add_parser("profile", help="time each stage per method against mesh size")
    prof.add_argument("--methods", default="all")
    prof.add_argument("--out", default="runs/profile")
    prof.add_argument("--sizes", default=(3, 4, 5), type=V.list_of(V.nonnegative_int), help="icosphere subdivisions (faces = 20 * 4**s)")
    prof.add_argument("--meshes", default="real-size,needle-scan,capsule-56k", type=V.poor_mesh_list,
                      help="real-like poor-triangle meshes to add (comma-separated, or 'none'): "
                           "real-size (56k faces), needle-scan (slivers), capsule-56k (fails the heat guard), "
                           "uv-capsule, anisotropic-cad")
    prof.add_argument("--repeats", type=V.positive_int, default=3)
    prof.add_argument("--train-meshes", type=V.positive_int, default=2, help="meshes per timed training epoch")
    prof.add_argument("--profile", default="tiny", choices=LEARNING_PROFILES,
                      help="training profile of learned methods (default: %(default)s)")
    prof.add_argument("--device", default="cpu")
    prof.set_defaults(func=cmd_profile)

    from bench.dataset_commands import add_dataset_parsers
    from reports.cli_commands import add_report_parsers

    add_report_parsers(sub)
    add_dataset_parsers(sub)

    evaluate = sub.add_parser("evaluate", help="score predictions made elsewhere (one file per mesh id) as a "
                                               "method of a run folder")
    evaluate.add_argument("--predictions", required=True, help="folder of <mesh id>.npy / .txt files")
    evaluate.add_argument("--name", required=True, help="the method label in results and reports")
    evaluate.add_argument("--kind", default="saliency", choices=("saliency", "points"),
                          help="saliency: one value per vertex (tuning and test meshes, (t, d) tuned like a "
                               "built-in method); points: vertex ids or x y z positions (test meshes, scored as given)")
    add_run_options(evaluate)
    evaluate.set_defaults(func=cmd_evaluate, dataset=None)

    export = sub.add_parser("export", help="write a unit's stored saliency (or points) as a predictions folder, "
                                           "or the run's tuning and test meshes as OBJ")
    export.add_argument("run_dir")
    export.add_argument("--method", default=None)
    export.add_argument("--seed", type=V.nonnegative_int, default=0)
    export.add_argument("--to", required=True, help="folder to write <mesh id>.npy / .txt / .obj into")
    export.add_argument("--kind", default="saliency", choices=("saliency", "points", "meshes"),
                        help="meshes: the tuning and test meshes, vertex order kept (what predictions index)")
    export.add_argument("--cache-dir", default=None)
    export.add_argument("--no-cache", action="store_true")
    export.set_defaults(func=cmd_export)

    pred = sub.add_parser("predict", help="predict Schelling points on one mesh file")
    pred.add_argument("mesh", help="OBJ/OFF/PLY/STL file")
    pred.add_argument("--method", default="curvature")
    pred.add_argument("--checkpoint", default=None, help="checkpoint of a learned method")
    pred.add_argument("--seed", type=V.nonnegative_int, default=0)
    pred.add_argument("--device", default="auto")
    pred.add_argument("--run", default=None, help="run folder: use its tuned t and d (and checkpoint) for --method")
    pred.add_argument("--top-percent", type=V.percent, default=None,
                      help="t: percent of vertices kept as candidates (default: the run's tuned t with --run, "
                           f"else {DEFAULT_TOP_PERCENT:g})")
    pred.add_argument("--min-separation", type=V.nonnegative, default=None,
                      help="d: minimum geodesic distance between points, times the normaliser (default: the run's "
                           f"tuned d with --run, else {DEFAULT_MIN_SEPARATION:g} x sqrt(area))")
    pred.add_argument("--json", action="store_true")
    pred.set_defaults(func=cmd_predict)
    return parser


def main(argv: list[str] | None = None) -> int:
    from concurrent.futures.process import BrokenProcessPool

    from bench.executors import ExecutorError
    from bench.runner import UnitFailed
    from geometry.io import MeshLoadError
    from methods.registry import UnknownMethodError
    from shapes.errors import DatasetError

    args = make_parser().parse_args(argv)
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


def entry() -> None:
    """The console command: warnings as one line each (`bench.warning_lines`), then `main`."""
    from bench import warning_lines

    warning_lines.install()
    sys.exit(main())


if __name__ == "__main__":
    entry()
