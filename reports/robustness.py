"""The robustness axis in numbers: F1 under each perturbation against clean F1, per method.

From the long results (rows with ``perturbation = kind@level`` beside the clean ``none``
rows of the same test meshes, metric ``f1``); each method's per-mesh F1 is averaged over its
seeds first, and every comparison is paired by mesh:

- per (method, perturbation): mean F1 with a 95% bootstrap CI over meshes; the clean mean F1
  on the same meshes; the paired difference ΔF1 = perturbed − clean with its 95% paired
  bootstrap CI; and F1 retained = mean perturbed F1 / mean clean F1;
- per method, the one-number summary **retained F1**: the mean over every perturbation level
  of the run of (mean perturbed F1 / mean clean F1), over the meshes that have every level,
  with a 95% bootstrap CI from resampling those meshes (the same resample for every level).
  1.0 means no loss; it is undefined (n/a) when the clean F1 is 0.

Pure functions of a DataFrame; `reports.report` writes the tables and figures.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

from metrics.aggregate import bootstrap_mean_ci
from reports.table_model import NA, Cell, Table, fmt
from shapes.perturb import KINDS, Perturbation

CLEAN = "none"
DIGITS = 3


@dataclass(frozen=True)
class LevelStats:
    method: str
    perturbation: str
    kind: str
    level: float
    n_meshes: int
    f1: float
    f1_low: float
    f1_high: float
    clean_f1: float
    clean_low: float
    clean_high: float
    delta: float
    delta_low: float
    delta_high: float
    retained: float | None


@dataclass(frozen=True)
class MethodSummary:
    method: str
    clean_f1: float
    n_levels: int
    n_meshes: int
    retained: float | None
    retained_low: float | None
    retained_high: float | None
    worst: str  # the perturbation with the lowest retained F1


def per_mesh_f1(results: pd.DataFrame) -> pd.DataFrame:
    """(method, perturbation, mesh_id) -> F1 averaged over seeds, test rows only."""
    part = results[(results["metric"] == "f1") & np.isfinite(results["value"].astype(float))]
    if "split" in part:
        part = part[part["split"] == "test"]
    return part.groupby(["method", "perturbation", "mesh_id"], sort=False)["value"].mean()


def perturbation_order(labels) -> list[str]:
    """kind@level labels in KINDS order, then by level (strength as listed in KINDS' defaults)."""
    parsed = []
    for label in labels:
        if label == CLEAN:
            continue
        try:
            parsed.append(Perturbation.from_label(label))
        except ValueError:
            continue
    kinds = list(KINDS)
    return [p.label for p in sorted(set(parsed), key=lambda p: (kinds.index(p.kind), _strength(p)))]


def _strength(p: Perturbation) -> float:
    return -p.level if p.kind == "decimate" else p.level  # fewer vertices kept = stronger


def level_stats(results: pd.DataFrame, *, n_resamples: int = 2000, seed: int = 0) -> list[LevelStats]:
    f1 = per_mesh_f1(results)
    out = []
    methods = list(dict.fromkeys(f1.index.get_level_values("method")))
    labels = perturbation_order(set(f1.index.get_level_values("perturbation")))
    for method in methods:
        by_pert = f1.loc[method]
        if CLEAN not in by_pert.index.get_level_values(0):
            continue
        clean = by_pert.loc[CLEAN]
        for label in labels:
            if label not in by_pert.index.get_level_values(0):
                continue
            pert = by_pert.loc[label]
            common = pert.index.intersection(clean.index)
            if not len(common):
                continue
            p, c = pert.loc[common].to_numpy(float), clean.loc[common].to_numpy(float)
            f1_ci = bootstrap_mean_ci(values=p, n_resamples=n_resamples, seed=seed)
            c_ci = bootstrap_mean_ci(values=c, n_resamples=n_resamples, seed=seed)
            d_ci = bootstrap_mean_ci(values=p - c, n_resamples=n_resamples, seed=seed)
            parsed = Perturbation.from_label(label)
            out.append(LevelStats(method, label, parsed.kind, parsed.level, len(common), f1_ci.mean, f1_ci.low,
                                  f1_ci.high, c_ci.mean, c_ci.low, c_ci.high, d_ci.mean, d_ci.low, d_ci.high,
                                  float(p.mean() / c.mean()) if c.mean() > 0 else None))
    return out


def method_summaries(results: pd.DataFrame, *, n_resamples: int = 2000, seed: int = 0) -> list[MethodSummary]:
    """The retained-F1 summary per method (module docstring), with its bootstrap CI."""
    f1 = per_mesh_f1(results)
    stats = level_stats(results, n_resamples=n_resamples, seed=seed)
    out = []
    for method in dict.fromkeys(s.method for s in stats):
        mine = [s for s in stats if s.method == method]
        table = f1.loc[method].unstack(0)  # mesh x perturbation
        labels = [s.perturbation for s in mine]
        complete = table[[CLEAN, *labels]].dropna()
        clean = complete[CLEAN].to_numpy(float)
        levels = complete[labels].to_numpy(float).T  # (L, N)
        worst = min(mine, key=lambda s: -np.inf if s.retained is None else s.retained).perturbation
        if not len(clean) or clean.mean() <= 0:
            out.append(MethodSummary(method, float(clean.mean()) if len(clean) else float("nan"), len(labels),
                                     len(clean), None, None, None, worst))
            continue
        retained = float((levels.mean(axis=1) / clean.mean()).mean())
        rng = np.random.default_rng(seed)
        idx = rng.integers(0, len(clean), size=(n_resamples, len(clean)))
        clean_means = clean[idx].mean(axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            boot = (levels[:, idx].mean(axis=2) / clean_means[None, :]).mean(axis=0)
        boot = boot[np.isfinite(boot)]
        low, high = (np.quantile(boot, [0.025, 0.975]) if len(clean) > 1 and len(boot) else (retained, retained))
        out.append(MethodSummary(method, float(clean.mean()), len(labels), len(clean), retained, float(low),
                                 float(high), worst))
    return out


def _ci(mean, low, high, *, signed=False) -> str:
    return f"{fmt(mean, DIGITS, signed=signed)} [{fmt(low, DIGITS, signed=signed)}, {fmt(high, DIGITS, signed=signed)}]"


def robustness_table(results: pd.DataFrame, **kwargs) -> Table:
    """F1 per method per perturbation level: CI, clean F1 on the same meshes, paired ΔF1, retained."""
    stats = level_stats(results, **kwargs)
    columns = ["perturbation", "method", "F1 [95% CI]", "clean F1", "ΔF1 vs clean [95% paired CI]", "retained",
               "meshes"]
    rows, records = [], []
    order = perturbation_order({x.perturbation for x in stats})
    for s in sorted(stats, key=lambda s: order.index(s.perturbation)):
        drop_significant = s.delta_high < 0
        rows.append([Cell(s.perturbation), Cell(s.method), Cell(_ci(s.f1, s.f1_low, s.f1_high)),
                     Cell(fmt(s.clean_f1, DIGITS)),
                     Cell(_ci(s.delta, s.delta_low, s.delta_high, signed=True), bold=drop_significant),
                     Cell(NA if s.retained is None else f"{100 * s.retained:.0f}%"), Cell(str(s.n_meshes))])
        records.append(asdict(s))
    return Table(name="robustness", title="F1 under perturbation (test split, no refitting or retuning)",
                 columns=columns, rows=rows, records=records,
                 notes=["ΔF1: per-mesh F1 under the perturbation minus clean F1 on the same mesh, seeds averaged "
                        "per mesh first; bold: the paired 95% CI lies below 0. retained: mean perturbed F1 / mean "
                        "clean F1."])


def summary_table(results: pd.DataFrame, **kwargs) -> Table:
    """One row per method: clean F1, retained F1 over all levels [CI], the worst perturbation."""
    summaries = sorted(method_summaries(results, **kwargs), key=lambda s: -(s.retained or -1.0))
    columns = ["method", "clean F1", "retained F1 [95% CI]", "levels", "meshes", "worst perturbation"]
    rows = [[Cell(s.method), Cell(fmt(s.clean_f1, DIGITS)),
             Cell(NA if s.retained is None else _ci(s.retained, s.retained_low, s.retained_high)),
             Cell(str(s.n_levels)), Cell(str(s.n_meshes)), Cell(s.worst)] for s in summaries]
    return Table(name="robustness_summary", title="Retained F1 per method over every perturbation level",
                 columns=columns, rows=rows, records=[asdict(s) for s in summaries],
                 notes=["retained F1 = mean over the run's perturbation levels of (mean perturbed F1 / mean clean "
                        "F1) on the meshes that have every level; 1.0 = no loss. CI: 95% bootstrap over meshes."])


def has_perturbations(results: pd.DataFrame) -> bool:
    return "perturbation" in results and bool((results["perturbation"] != CLEAN).any())
