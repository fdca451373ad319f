"""The small command-line runs the CLI, report and robustness tests build: the TINY dataset's
flags and one helper that runs `bench run` on it."""
from __future__ import annotations

from pathlib import Path

# the dataset flags of the small CLI runs: 12 synthetic v1 shapes (2 per category)
TINY = ["--dataset", "synthetic-v1", "--n-shapes", "12", "--seed", "0"]
# the methods and options of the small run with a learned unit (two epochs of tiny PointNet++)
SMALL_LEARNED_RUN = ("random,curvature,pointnet2", "--profile", "tiny", "--option", "pointnet2.epochs=2")


def tiny_run(work: Path, methods: str, *options: str) -> Path:
    """`bench run` of `methods` on the TINY dataset into work/run (its geometry cache in
    work/cache), with any further `bench run` flags (`options`); returns the run folder."""
    from bench.cli import main

    out = work / "run"
    assert main(["run", "--methods", methods, *TINY, *options, "--out", str(out),
                 "--cache-dir", str(work / "cache")]) == 0
    return out
