"""`bench ls`: the registered methods (built-in, then the installed plugins with where they come
from, `methods.plugins`) and datasets."""
from __future__ import annotations

import json
from dataclasses import asdict

from bench.cli.options import add_format_option
from methods.registry import REGISTRY, installed_plugins, plugin_problems
from shapes.catalog import DATASETS, plugin_datasets


def add_parser(subparsers):
    parser = subparsers.add_parser("ls", help="list methods and datasets")
    add_format_option(parser, "the listing: one line per method and dataset, or JSON for programs (every registry "
                              "field)")
    return parser


def run(args) -> int:
    installed = installed_plugins()
    methods = [*REGISTRY.values(), *installed.values()]
    datasets = [*DATASETS.values(), *plugin_datasets().values()]
    if args.format == "json":
        print(json.dumps({"methods": [asdict(spec) for spec in methods],
                          "plugins_left_out": plugin_problems(),
                          "datasets": [asdict(spec) for spec in datasets]}, indent=1))
        return 0
    width = max(len(name) for name in [*(m.name for m in methods), *(d.name for d in datasets)]) + 1
    print("methods:")
    for spec in methods:
        tags = ("learned" if spec.learned else "classical") + ("" if spec.in_all else ", not in 'all'")
        origin = "" if spec.source == "built-in" else f" ({spec.source})"
        print(f"  {spec.name:<{width}} {spec.description} [{tags}]{origin}")
    for reason in plugin_problems().values():
        print(f"  ({reason})")
    print("datasets:")
    for dataset in datasets:
        origin = "" if dataset.source == "built-in" else f" ({dataset.source})"
        print(f"  {dataset.name:<{width}} {dataset.description}{origin}")
    return 0
