"""`bench ls`: the registered methods and datasets."""
from __future__ import annotations

import json
from dataclasses import asdict

from bench.cli.options import add_format_option
from methods.registry import REGISTRY
from shapes.catalog import DATASETS


def add_parser(subparsers):
    parser = subparsers.add_parser("ls", help="list methods and datasets")
    add_format_option(parser, "the listing: one line per method and dataset, or JSON for programs (every registry "
                              "field)")
    return parser


def run(args) -> int:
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
    for dataset in DATASETS.values():
        print(f"  {dataset.name:<{width}} {dataset.description}")
    return 0
