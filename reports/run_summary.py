"""A run's summary, computed once and rendered twice: the Markdown `bench run` prints, and the JSON
it writes beside results.csv (``summary.json``) and prints with ``--format json``.

What it holds, all from the stored results (clean test rows, `reports.tables.report_data`):
- per method: mean, 95% bootstrap CI and n (meshes) of F1, TPR, FDR and MDE
  (`reports.summary.summarise` with the run's bootstrap settings), the seeds of its rows
  (`reports.run_history.seeds_shown`), and the (t, d) each of its units chose on the tuning split;
- the like-for-like paired differences of per-mesh F1 (`reports.significance.grouped_differences`,
  the report's "Paired differences" table).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

from bench.store import RunStore, atomic_write_json
from reports.run_history import seeds_shown
from reports.run_tables import paired_table
from reports.significance import METRIC as PAIRED_METRIC
from reports.significance import PairedDifference
from reports.summary import HEADLINE, markdown_summary
from reports.tables import RunData, report_data

SUMMARY_VERSION = 1


@dataclass(frozen=True)
class MethodExtraction:
    """The (t, d) one unit chose on the tuning split; None for a unit scored from given points."""

    seed: int
    top_percent: float | None
    min_separation: float | None


@dataclass(frozen=True)
class RunSummary:
    """The numbers both renderings show (see the module docstring)."""

    data: RunData  # the loaded run (test rows, run.json, per-method summary)
    seeds: dict  # {method: sorted seeds of its rows}
    extraction: dict  # {method: [MethodExtraction per seed]}
    paired: list  # [PairedDifference], the report's order

    @property
    def methods(self) -> list[str]:
        return list(self.data.methods)


def _extraction(data: RunData, method: str, seeds: list[int]) -> list[MethodExtraction]:
    out = []
    for seed in seeds:
        unit = data.record.units.get(RunStore.unit_name(method, seed))
        if unit is None or unit.extraction.get("given_points") or unit.top_percent is None:
            out.append(MethodExtraction(seed=seed, top_percent=None, min_separation=None))
        else:
            out.append(MethodExtraction(seed=seed, top_percent=unit.top_percent, min_separation=unit.min_separation))
    return out


def run_summary(run_dir: str | Path) -> RunSummary:
    """Summarise a run folder from its stored results (nothing is recomputed but the statistics)."""
    data = report_data(run_dir)
    seeds = seeds_shown(data.results, data.methods)
    return RunSummary(data=data, seeds=seeds, extraction={m: _extraction(data, m, s) for m, s in seeds.items()},
                      paired=list(data.paired()))


# ---------------------------------------------------------------- JSON


def _number(v):
    """A finite float, an int, or None (JSON has no NaN)."""
    if v is None:
        return None
    if isinstance(v, bool):
        return v
    v = v.item() if hasattr(v, "item") else v
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _clean(value):
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return _number(value)


def summary_record(summary: RunSummary) -> dict:
    """The JSON form: {"dataset", "split", "run", "results", "run_record", "metrics", "bootstrap",
    "methods": [{"method", "seeds", "n_meshes", "metrics": {metric: {"mean", "ci_low", "ci_high",
    "n"}}, "extraction": [{"seed", "top_percent", "min_separation"}]}], "paired_differences":
    [{"group", "reference", "method", "metric", "mean_diff", "ci_low", "ci_high", "excludes_zero",
    "n_meshes", "n_seeds_ref", "n_seeds_other", "seed_diffs", "seed_sd"}]}; missing values are null."""
    data = summary.data
    store = RunStore(data.root)
    methods = []
    for method in summary.methods:
        row = data.summary.loc[method]
        metrics = {m: {"mean": row.get(m), "ci_low": row.get(f"{m}_low"), "ci_high": row.get(f"{m}_high"),
                       "n": row.get(f"n_{m}")} for m in HEADLINE}
        methods.append({"method": method, "seeds": summary.seeds.get(method, []),
                        "n_meshes": int(data.results[data.results["method"] == method]["mesh_id"].nunique()),
                        "metrics": metrics, "extraction": [asdict(e) for e in summary.extraction.get(method, [])]})
    paired = [{"group": p.group, "reference": p.reference, "method": p.method, "metric": PAIRED_METRIC,
               **{k: v for k, v in asdict(p).items() if k not in ("group", "reference", "method")}}
              for p in summary.paired]
    return _clean({"version": SUMMARY_VERSION, "dataset": data.dataset, "split": "test", "run": str(data.root),
                   "results": str(store.results_path), "run_record": str(store.record_path),
                   "metrics": list(HEADLINE), "bootstrap": {**data.bootstrap, "ci": 0.95},
                   "methods": methods, "paired_differences": paired})


def write_summary(summary: RunSummary) -> Path:
    """Write RUN_DIR/summary.json (atomically) and return its path."""
    path = RunStore(summary.data.root).summary_path
    atomic_write_json(path, summary_record(summary))
    return path


# ---------------------------------------------------------------- Markdown


def _extraction_text(items: list[MethodExtraction]) -> str:
    cells = [f"t {e.top_percent:g}%, d {e.min_separation:g}" if e.top_percent is not None else "given points"
             for e in items]
    if len(set(cells)) == 1:
        return cells[0]
    return "; ".join(f"seed {e.seed}: {c}" for e, c in zip(items, cells, strict=True))


def summary_markdown(summary: RunSummary) -> str:
    """The Markdown `bench run` prints: the per-method table, each method's seeds and chosen (t, d),
    and the paired differences when the run has any."""
    data = summary.data
    lines = [markdown_summary(data.summary.reset_index(drop=True)), "",
             "| method | seeds | chosen (t, d) on the tuning split |", "|---|---|---|"]
    lines += [f"| {m} | {', '.join(str(s) for s in summary.seeds.get(m, []))} | "
              f"{_extraction_text(summary.extraction.get(m, []))} |" for m in summary.methods]
    table = paired_table(data) if summary.paired else None
    if table is not None:
        lines += ["", f"### {table.title}", "", table.to_markdown().rstrip("\n")]
    return "\n".join(lines)


__all__ = ["MethodExtraction", "PairedDifference", "RunSummary", "run_summary", "summary_markdown",
           "summary_record", "write_summary"]
