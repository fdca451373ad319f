"""The harness: configs, the run grid, caching, the results store, and the `bench` CLI.

The Python API (`bench.api`), one import for notebooks and scripts:

    from bench import load_run, predict, score, paired_difference
"""
from bench.api import (
                       DEFAULT_MIN_SEPARATION,
                       DEFAULT_TOP_PERCENT,
                       MethodLoadError,
                       Prediction,
                       Run,
                       Score,
                       load_method,
                       load_run,
                       paired_difference,
                       predict,
                       score,
)

__all__ = ["DEFAULT_MIN_SEPARATION", "DEFAULT_TOP_PERCENT", "MethodLoadError", "Prediction", "Run", "Score",
           "load_method", "load_run", "paired_difference", "predict", "score"]
