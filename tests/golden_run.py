"""The tiny deterministic run whose aggregated numbers are pinned in tests/golden/.

`python -m tests.golden_run --update` (or `make golden`) reruns it and rewrites the golden
file explicitly; the test suite only ever compares against it (tests/test_golden.py).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from bench.cli import main

GOLDEN_FILE = Path(__file__).resolve().parent / "golden" / "tiny_synthetic.json"
# synthetic v1 (its numbers predate v2 and stay comparable), 60 shapes (10 per category: 41 fitted + 7 tuning /
# 12 test), the tiny learned profile, SP on 1,000
# simplified vertices instead of the paper's 3,000, and one robustness level (normal noise at
# 0.3 mean edge lengths): it checks the pipeline, not paper settings.
RUN_ARGS = ["--methods", "all", "--dataset", "synthetic-v1", "--n-shapes", "60", "--profile", "tiny",
            "--device", "cpu", "--seed", "0", "--option", "sp.target_vertices=1000", "--perturb", "noise@0.3"]


def run_tiny(out: Path, cache_dir: Path | None = None) -> int:
    extra = ["--cache-dir", str(cache_dir)] if cache_dir else []
    return main(["run", *RUN_ARGS, "--out", str(out), *extra])


def check(out: Path, *, update: bool = False) -> int:
    return main(["check", str(out), "--golden", str(GOLDEN_FILE), *(["--update"] if update else [])])


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="runs/golden-tiny")
    parser.add_argument("--update", action="store_true", help="rewrite the golden file from this run")
    parser.add_argument("--cache-dir", default=None, help="geometry cache (default: the run's usual one)")
    args = parser.parse_args()
    code = run_tiny(Path(args.out), cache_dir=Path(args.cache_dir) if args.cache_dir else None)
    sys.exit(code or check(Path(args.out), update=args.update))
