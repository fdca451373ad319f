"""Paired differences of a per-mesh metric between two methods of a results table: the statistic
behind every "A beats B" claim of the suite.

1. each method's per-mesh value is averaged over that method's seeds;
2. the two (N,) per-mesh vectors are paired by ``mesh_id`` over the meshes both methods have,
   and the difference vector d = reference − other is formed;
3. the mean of d gets a 95% paired bootstrap CI: mesh indices of d are resampled
   (`metrics.aggregate.bootstrap_mean_ci`). ``excludes_zero`` is True when that CI does not
   contain 0 (never for fewer than 2 paired meshes, where the CI collapses to the mean).

The spread over seeds: when both methods have two or more seeds in common, seed k of the
reference is paired with seed k of the other (mean over their common meshes of the per-mesh
difference), and the sd (ddof=1) of these per-seed differences is reported. When only one of
the two has several seeds, each of its seeds is paired with the other's single seed. With one
seed each there is no spread (``seed_diffs`` empty, ``seed_sd`` None).

Which pairs a report compares (like for like, by loss and network) is the reports' business
(`reports.significance`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from metrics.aggregate import bootstrap_mean_ci
from metrics.rows import clean_test_rows

METRIC = "f1"


@dataclass(frozen=True)
class PairedDifference:
    """Reference minus `method` on per-mesh F1 (see the module docstring)."""

    reference: str
    method: str
    n_meshes: int  # meshes both methods have
    mean_diff: float  # mean over paired meshes of (reference − method), seeds averaged per mesh first
    ci_low: float
    ci_high: float
    excludes_zero: bool  # the paired CI does not contain 0
    n_seeds_ref: int
    n_seeds_other: int
    seed_diffs: list[float] = field(default_factory=list)  # per paired seed: mean difference over meshes
    seed_sd: float | None = None  # sd (ddof=1) of seed_diffs; None with fewer than 2
    group: str | None = None  # one of GROUPS (`grouped_differences`); None from `paired_differences`


def _per_seed_mesh(rows: pd.DataFrame) -> pd.DataFrame:
    """(seed x mesh_id) table of values (mean of duplicate rows), NaN where a seed lacks a mesh."""
    return rows.groupby(["seed", "mesh_id"])["value"].mean().unstack("mesh_id")


def _seed_pairs(ref_seeds: list, other_seeds: list) -> list[tuple]:
    """(reference seed, other seed) pairs for the spread over seeds (see the module docstring)."""
    if len(ref_seeds) > 1 and len(other_seeds) > 1:
        common = [s for s in ref_seeds if s in set(other_seeds)]
        return [(s, s) for s in common]
    if len(ref_seeds) > 1:
        return [(s, other_seeds[0]) for s in ref_seeds]
    if len(other_seeds) > 1:
        return [(ref_seeds[0], s) for s in other_seeds]
    return []


def paired_difference(ref_rows: pd.DataFrame, other_rows: pd.DataFrame, *, reference: str, method: str,
                      n_resamples: int = 2000, seed: int = 0) -> PairedDifference | None:
    """Paired per-mesh difference (reference − other) of two methods' rows; None without common meshes.

    Args:
        ref_rows, other_rows: rows of one metric (mesh_id, seed, value) of the two methods.
        reference, method: names recorded in the result.
        n_resamples, seed: bootstrap resamples and resampling seed.
    """
    ref, other = _per_seed_mesh(ref_rows), _per_seed_mesh(other_rows)
    ref_mesh, other_mesh = ref.mean(axis=0), other.mean(axis=0)  # (N,) per mesh, averaged over seeds
    common = sorted(set(ref_mesh.index) & set(other_mesh.index))
    if not common:
        return None
    diff = (ref_mesh.loc[common] - other_mesh.loc[common]).to_numpy(dtype=np.float64)  # (N,)
    s = bootstrap_mean_ci(values=diff, n_resamples=n_resamples, seed=seed)
    seed_diffs = []
    for ref_seed, other_seed in _seed_pairs(sorted(ref.index), sorted(other.index)):
        d = (ref.loc[ref_seed, common] - other.loc[other_seed, common]).dropna()
        if len(d):
            seed_diffs.append(float(d.mean()))
    seed_sd = float(np.std(seed_diffs, ddof=1)) if len(seed_diffs) > 1 else None
    return PairedDifference(reference=reference, method=method, n_meshes=len(common), mean_diff=s.mean,
                            ci_low=s.low, ci_high=s.high, excludes_zero=len(common) > 1 and (s.low > 0 or s.high < 0),
                            n_seeds_ref=int(len(ref.index)), n_seeds_other=int(len(other.index)),
                            seed_diffs=seed_diffs, seed_sd=seed_sd)


def paired_differences(results: pd.DataFrame, *, reference: str, methods: list[str] | None = None,
                       n_resamples: int = 2000, seed: int = 0, metric: str = METRIC) -> list[PairedDifference]:
    """The reference against every other method of `results`; [] when the reference has no clean rows.

    Args:
        results: long-format results (see `clean_test_rows`).
        reference: the method subtracted from (reference − other).
        methods: the other methods, in output order (default: the results' order); the
            reference and methods without clean rows are skipped.
        n_resamples, seed: bootstrap resamples and resampling seed (the run's eval config).
        metric: the per-mesh metric compared.
    Returns:
        One PairedDifference per other method sharing at least one mesh with the reference.
    """
    rows = clean_test_rows(results, metric=metric)
    by_method = dict(tuple(rows.groupby("method", sort=False)))
    if reference not in by_method:
        return []
    order = methods if methods is not None else list(dict.fromkeys(rows["method"]))
    out = []
    for method in order:
        if method == reference or method not in by_method:
            continue
        pair = paired_difference(by_method[reference], by_method[method], reference=reference, method=method,
                                 n_resamples=n_resamples, seed=seed)
        if pair is not None:
            out.append(pair)
    return out
