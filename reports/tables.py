"""Tables rendered from a stored run folder (never re-runs a method).

Tables (each as Markdown, LaTeX booktabs tabular and CSV, see `Table`):
- Table 1: every method's F1 / TPR / FDR / MDE (mean and 95% bootstrap CI over test meshes,
  from `reports.summary.summarise`), best measured value per column in bold (respecting the
  arrow), the paper's numbers beside it. Row order: the paper's Table 1 order (rows of methods
  not in the run are absent; rows without public code appear with reported numbers only,
  marked "no public code"), then the suite's extra methods (random, curvature, ...) at the
  END, in the run's method order. Ablation variants (`schellingformer[...]`) go to Table 2.
  Deltas (ours - reported) appear only when the run's dataset is "schelling2012", the data
  the paper reports on; otherwise the reported columns are labelled as coming from other data.
- Table 2: the SchellingFormer ablation (`methods.ablations.ABLATION_GRID`, method names from
  `ablation_variant_name`).
- Table 3: the suite's MeshCNN under the region loss (`meshcnn-sphm`, the DS-Net-style CNN the paper
  names) and its point CNN (`dgcnn-sphm`) vs SchellingFormer: same loss, budget
  and extraction, different inputs (`TABLE3_CNN_NOTE`).
- Per-category F1: rows category, columns method.
The paired-difference and training-budget tables are `reports.run_tables`.
With several seeds, per-metric "sd over seeds" columns (std, ddof=1, of the per-seed means over
test meshes) are added. The cells, formats and writers are `reports.table_model`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from bench.api import Run, load_run
from bench.run_record import RunRecord
from methods.ablations import ABLATION_GRID, ablation_method_name
from metrics.detection import HIGHER_IS_BETTER
from metrics.rows import clean_test_rows
from reports import reported as rep
from reports import significance as sig
from reports.recorded_spread import one_seed_note
from reports.summary import HEADLINE, arrow, summarise
from reports.table_model import DASH, NA, Cell, Table, fmt
from shapes.catalog import recorded_dataset

DIGITS = {"f1": 3, "tpr": 3, "fdr": 3, "mde": 4}
LABELS = {"f1": "F1", "tpr": "TPR", "fdr": "FDR", "mde": "MDE"}
NO_CODE = "no public code"

# ---------------------------------------------------------------- ablation naming

ABLATION_BASE = "schellingformer"
FULL_FEATURES = "xyz+gauss+gaussdiff"
_FEATURE_FLAGS = {"xyz": "Coordinates", "gauss": "Gaussian", "gaussdiff": "GaussDiff"}


def ablation_variant_name(features: str, laplacian: bool) -> str:
    """The method name of one ablation variant of SchellingFormer.

    The full model (all features, Laplacian attention on) is plain ``schellingformer``;
    every other variant is ``schellingformer[features=<features>,laplacian=<on|off>]``, e.g.
    ``schellingformer[features=xyz,laplacian=off]``. `features` is a "+"-joined subset of
    xyz, gauss, gaussdiff.
    """
    parts = features.split("+")
    unknown = [p for p in parts if p not in _FEATURE_FLAGS]
    if unknown or not parts:
        raise ValueError(f"unknown ablation features {features!r} (use a '+'-joined subset of "
                         f"{', '.join(_FEATURE_FLAGS)})")
    return ablation_method_name(features, laplacian)


def _ablation_aliases(features: str, laplacian: bool) -> list[str]:
    name = ablation_variant_name(features, laplacian)
    explicit = f"{ABLATION_BASE}[features={features},laplacian={'on' if laplacian else 'off'}]"
    return list(dict.fromkeys([name, explicit]))


def is_ablation_variant(method: str) -> bool:
    return method.startswith(ABLATION_BASE + "[")


# ---------------------------------------------------------------- run data


@dataclass
class RunData:
    """What the tables need from a run folder (`report_data`): the `bench.api.Run`, its clean
    test rows and their summary."""

    run: Run
    results: pd.DataFrame  # test split, unperturbed rows only
    methods: list[str]  # measured methods, run order
    summary: pd.DataFrame  # reports.summary.summarise output, indexed by method
    seed_spread: dict = field(default_factory=dict)  # {method: {metric: sd over seed means}}
    _paired: list | None = field(default=None, repr=False)

    @property
    def root(self) -> Path:
        return self.run.root

    @property
    def record(self) -> RunRecord:
        """run.json, typed."""
        return self.run.record

    @property
    def bootstrap(self) -> dict:
        """Keyword arguments of the run's bootstrap: n_resamples and seed (eval config)."""
        ev = self.record.eval_config
        return {"n_resamples": int(ev.get("bootstrap_resamples", 2000)), "seed": int(ev.get("bootstrap_seed", 0))}

    def paired(self) -> list[sig.PairedDifference]:
        """The like-for-like paired differences (`sig.grouped_differences`, display order within a
        group), computed once; [] without a SchellingFormer or a network trained on both losses."""
        if self._paired is None:
            self._paired = sig.grouped_differences(self.results, methods=method_display_order(self),
                                                   **self.bootstrap)
        return self._paired

    @property
    def config(self) -> dict:
        return self.record.config

    @property
    def dataset(self) -> str:
        return recorded_dataset(self.record.dataset or "unknown")

    @property
    def comparable_with_paper(self) -> bool:
        return self.dataset == rep.REPORTED_DATASET

    @property
    def multi_seed(self) -> bool:
        return bool(len(self.summary)) and int(self.summary["seeds"].max()) > 1

    def has(self, method: str) -> bool:
        return method in self.summary.index

    def value(self, method: str, metric: str, suffix: str = "") -> float | None:
        if not self.has(method):
            return None
        v = self.summary.loc[method].get(f"{metric}{suffix}")
        return None if v is None or (isinstance(v, float) and math.isnan(v)) else float(v)


def seed_spread(results: pd.DataFrame, metrics=HEADLINE) -> dict:
    """{method: {metric: std (ddof=1) over seeds of the mean over test meshes}}, >1 seed only."""
    out: dict = {}
    for method, part in results.groupby("method", sort=False):
        if part["seed"].nunique() < 2:
            continue
        out[method] = {}
        for metric in metrics:
            means = part[part["metric"] == metric].groupby("seed")["value"].mean()
            out[method][metric] = float(means.std(ddof=1)) if len(means) > 1 else None
    return out


def report_data(run: Run | str | Path) -> RunData:
    """The tables' view of a run (a `bench.api.Run` or its folder, read by `bench.api.load_run`):
    its clean test rows (`metrics.rows.clean_test_rows`), the methods with rows in run order, and
    the per-method summary with the run's bootstrap."""
    run = run if isinstance(run, Run) else load_run(run)
    results = clean_test_rows(run.results)
    methods = [m for m in dict.fromkeys(run.record.methods + list(dict.fromkeys(results["method"])))
               if (results["method"] == m).any()]
    ev = run.record.eval_config
    summary = summarise(results, methods_order=methods, n_resamples=int(ev.get("bootstrap_resamples", 2000)),
                        seed=int(ev.get("bootstrap_seed", 0)))
    summary = summary.set_index("method", drop=False) if len(summary) else pd.DataFrame(
        columns=["method", "seeds"]).set_index("method", drop=False)
    return RunData(run=run, results=results, methods=methods, summary=summary, seed_spread=seed_spread(results))


def fmt_ci(data: RunData, method: str, metric: str) -> str:
    mean = data.value(method, metric)
    if mean is None:
        return NA
    d = DIGITS[metric]
    low, high = data.value(method, metric, "_low"), data.value(method, metric, "_high")
    return f"{mean:.{d}f} [{low:.{d}f}, {high:.{d}f}]"


def fmt_reported(v: float | None) -> str:
    """The paper's number with its own digits (at least 4 decimals: 0.016 -> 0.0160)."""
    if v is None:
        return DASH
    decimals = len(repr(float(v)).split(".")[1])
    return f"{v:.{max(4, decimals)}f}"


def best_methods(data: RunData, methods: list[str], metric: str) -> set[str]:
    """Methods whose mean is the best of `methods` on `metric` (ties all bold)."""
    values = {m: data.value(m, metric) for m in methods}
    values = {m: v for m, v in values.items() if v is not None}
    if len(values) < 2 or max(values.values()) - min(values.values()) <= 1e-12:
        return set()  # nothing to compare, or all tied: no bold
    best = max(values.values()) if HIGHER_IS_BETTER.get(metric, True) else min(values.values())
    return {m for m, v in values.items() if abs(v - best) <= 1e-12}


def reported_header(data: RunData, metric: str) -> str:
    base = f"{LABELS[metric]} reported"
    return base if data.comparable_with_paper else f"{base} (Chen 2012, not comparable)"


def delta_header(metric: str) -> str:
    return f"Δ{LABELS[metric]} (ours − reported)"


@dataclass(frozen=True)
class _BlockLayout:
    """Which column groups a Table 1-3 block has: seeds and sd (several seeds), the paper's
    numbers (any reported row), deltas (the run is on the paper's data)."""

    multi: bool
    any_reported: bool
    deltas: bool

    def columns(self, data: RunData, lead_columns: list[str]) -> list[str]:
        columns = list(lead_columns) + [f"{LABELS[m]} {arrow(m)}" for m in HEADLINE]
        if self.multi:
            columns += ["seeds"] + [f"{LABELS[m]} sd over seeds" for m in HEADLINE]
        if self.any_reported:
            columns += [reported_header(data, m) for m in HEADLINE]
            if self.deltas:
                columns += [delta_header(m) for m in HEADLINE]
        return columns + ["note"]

    def notes(self, data: RunData) -> list[str]:
        notes = [f"Ours: mean over {data.dataset} test meshes [95% bootstrap CI]; MDE over meshes with at "
                 "least one match; bold: best measured value per column (↑ higher is better, ↓ lower)."]
        if self.any_reported:
            if self.deltas:
                notes.append(f"Reported: {rep.SOURCE}, on the same Chen 2012 data; Δ = ours − reported.")
            else:
                notes.append(f"Reported: {rep.SOURCE}, measured on the Chen 2012 Schelling data, not on this "
                             f"run's {data.dataset!r} data: not comparable, so no deltas are shown.")
        if self.multi:
            notes.append("sd over seeds: standard deviation (ddof=1) of the per-seed means over test meshes; "
                         "the CI is over meshes of the seed-averaged per-mesh values.")
        notes.append(f"{DASH}: not reported / not applicable; {NA}: not available in this run.")
        return notes


def _measured_cells(data: RunData, method: str | None, ran: bool, best: dict, record: dict) -> list[Cell]:
    """Ours (mean [CI]) per headline metric; the record gets mean, CI and n."""
    cells = []
    for metric in HEADLINE:
        if ran:
            cells.append(Cell(fmt_ci(data, method, metric), bold=method in best[metric]))
        else:
            cells.append(Cell(DASH if method is None else NA))
        record[metric] = data.value(method, metric) if ran else None
        record[f"{metric}_low"] = data.value(method, metric, "_low") if ran else None
        record[f"{metric}_high"] = data.value(method, metric, "_high") if ran else None
        record[f"n_{metric}"] = int(data.summary.loc[method][f"n_{metric}"]) if ran else None
    return cells


def _seed_cells(data: RunData, method: str | None, ran: bool, record: dict) -> list[Cell]:
    """The seeds count and the sd over seeds per headline metric."""
    seeds = int(data.summary.loc[method]["seeds"]) if ran else None
    cells = [Cell(str(seeds) if seeds else DASH)]
    record["seeds"] = seeds
    for metric in HEADLINE:
        sd = data.seed_spread.get(method, {}).get(metric) if ran else None
        cells.append(Cell(fmt(sd, DIGITS[metric], missing=DASH)))
        record[f"{metric}_sd_seeds"] = sd
    return cells


def _reported_cells(data: RunData, method: str | None, ran: bool, reported_row: rep.ReportedRow | None,
                    deltas: bool, record: dict) -> list[Cell]:
    """The paper's number per headline metric, then (on the paper's data) ours minus it."""
    cells = []
    for metric in HEADLINE:
        v = reported_row.value(metric) if reported_row else None
        cells.append(Cell(fmt_reported(v)))
        record[f"{metric}_reported"] = v
    if deltas:
        for metric in HEADLINE:
            ours = data.value(method, metric) if ran else None
            v = reported_row.value(metric) if reported_row else None
            delta = ours - v if ours is not None and v is not None else None
            cells.append(Cell(fmt(delta, DIGITS[metric], missing=DASH, signed=True)))
            record[f"{metric}_delta"] = delta
    return cells


def _metric_block(data: RunData, rows_spec: list[tuple[str, str | None, rep.ReportedRow | None, str]],
                  lead_columns: list[str], lead_cells: list[list[str]], name: str, title: str,
                  notes: list[str]) -> Table:
    """Shared layout of Tables 1-3: lead columns, ours (CI), [sd], reported, [delta], note.

    rows_spec: (row label, suite method or None, reported row or None, note text).
    """
    measured = [m for _, m, _, _ in rows_spec if m and data.has(m)]
    best = {metric: best_methods(data, measured, metric) for metric in HEADLINE}
    layout = _BlockLayout(multi=data.multi_seed, any_reported=any(r is not None for _, _, r, _ in rows_spec),
                          deltas=data.comparable_with_paper)
    rows, records = [], []
    for (label, method, reported_row, note), lead in zip(rows_spec, lead_cells, strict=True):
        ran = bool(method) and data.has(method)
        cells = [Cell(label)] + [Cell(t) for t in lead]
        record = {"row": label, "method": method if ran else NA}
        for header, text in zip(lead_columns[1:], lead, strict=True):
            record[header] = text == "✓" if text in ("✓", "") else text
        cells += _measured_cells(data, method, ran, best, record)
        if layout.multi:
            cells += _seed_cells(data, method, ran, record)
        if layout.any_reported:
            cells += _reported_cells(data, method, ran, reported_row, layout.deltas, record)
        cells.append(Cell(note or ""))
        record.update(note=note or "", reported_data=rep.REPORTED_DATASET if reported_row else NA,
                      run_dataset=data.dataset)
        rows.append(cells)
        records.append(record)
    return Table(name=name, title=title, columns=layout.columns(data, lead_columns), rows=rows, records=records,
                 notes=layout.notes(data) + notes)


# ---------------------------------------------------------------- Table 1


def table1_rows(data: RunData) -> list[tuple[str, str | None, rep.ReportedRow | None, str]]:
    """(label, method, reported, note): paper order, then extra suite methods at the end."""
    out = []
    for row in rep.TABLE1:
        if row.suite_method is None:
            out.append((row.label, None, row, f"{NO_CODE}: reported only"))
        elif data.has(row.suite_method):
            out.append((f"{row.label} ({row.suite_method})", row.suite_method, row, ""))
    paper_methods = {r.suite_method for r in rep.TABLE1 if r.suite_method}
    for method in data.methods:
        if method not in paper_methods and not is_ablation_variant(method):
            out.append((method, method, None, "suite baseline, not in the paper"))
    return out


PAIRED_MARK = "†"
PAIRED_NOTE = (f"{PAIRED_MARK} the paired 95% CI of the F1 of the SchellingFormer trained on the same loss minus "
               f"this method's excludes zero: {sig.REFERENCE} for region-loss and classical rows, "
               f"{sig.REFERENCE_BCE} for BCE rows; a row without a SchellingFormer on its loss in this run, "
               "and the SchellingFormers themselves, are not marked (see the paired differences table).")


def one_seed_learned(data: RunData) -> list[str]:
    """The run's learned methods when every one of them has a single seed, else []."""
    learned = [m for m in data.methods if sig.training_kind(m).learned and data.has(m)]
    if not learned or any(int(data.summary.loc[m, "seeds"]) > 1 for m in learned):
        return []
    return learned


def seed_note(data: RunData) -> list[str]:
    """The one-seed note (`reports.recorded_spread`) for a run whose learned units have one seed each."""
    learned = one_seed_learned(data)
    return [one_seed_note(data.dataset, str(data.config.get("profile", "quick")), learned)] if learned else []


def options_note(data: RunData) -> str:
    """Which loss and optimizer options the learned rows used: every network of a loss at the
    loss's shared calibration cell, or each at its own best cell (bench calibrate)."""
    calibration = data.config.get("calibration") or {}
    if calibration.get("choice") == "per-network":
        return ("Learned rows: each network at its own best calibration cell (--calibration-choice per-network, "
                f"{calibration.get('file')}), so options differ between the networks of a loss.")
    where = f"{calibration.get('file')}" if calibration else "the built-in calibration (docs/calibration.md)"
    return f"Learned rows: every network of a loss at that loss's shared calibration cell ({where})."


def table1(data: RunData) -> Table:
    spec = table1_rows(data)
    notes = ["Row order: the paper's Table 1 order, then the suite's extra methods at the end (run order); "
             "methods of the paper that this run did not include are absent; ablation variants are in Table 2."]
    notes += seed_note(data)
    if data.has("meshcnn-sphm"):
        notes.append("DS-Net row: the suite's DS-Net-style stand-in meshcnn-sphm (MeshCNN under the region-aware "
                     "loss, as the paper describes DS-Net), not DS-Net's own code, which is not public.")
    table = _metric_block(data, spec, ["method"], [[] for _ in spec], "table1",
                          f"Table 1: detection on {data.dataset} (test split)", notes)
    _mark_paired(data, table)
    _mark_bounds(data, table)
    return table


BOUND_MARK = "‡"
BOUND_NOTE = (f"{BOUND_MARK} the chosen t or d of a unit lies on the hard bound of its axis (t 0.1% or 50%, "
              "d 0.01 or 0.5): the grid-edge rule could not move past it (metrics.tuning).")


def _mark_bounds(data: RunData, table: Table) -> None:
    """Append BOUND_MARK to the method cell of rows with a unit whose (t, d) ended on a hard bound."""
    bounded = {rec.method for rec in data.record.units.values() if rec.extraction.get("on_hard_bound")}
    marked = False
    for row, record in zip(table.rows, table.records, strict=True):
        record["extraction_on_hard_bound"] = record.get("method") in bounded
        if record.get("method") in bounded:
            row[0].text = f"{row[0].text} {BOUND_MARK}"
            marked = True
    if marked:
        table.notes.append(BOUND_NOTE)


def _mark_paired(data: RunData, table: Table) -> None:
    """Append PAIRED_MARK to the F1 cell of rows whose like-for-like difference (`sig.like_for_like`)
    excludes zero (in place)."""
    pairs = sig.like_for_like(data.paired())
    if not pairs:
        return
    col = table.columns.index(f"{LABELS['f1']} {arrow('f1')}")
    marked = False
    for row, record in zip(table.rows, table.records, strict=True):
        pair = pairs.get(record["method"])
        record["f1_paired_reference"] = pair.reference if pair else None
        record["f1_paired_excludes_zero"] = pair.excludes_zero if pair else None
        if pair and pair.excludes_zero:
            row[col].text = f"{row[col].text} {PAIRED_MARK}"
            marked = True
    if marked:
        table.notes.append(PAIRED_NOTE)


# ---------------------------------------------------------------- Table 2


def ablation_methods(data: RunData) -> list[str | None]:
    """Per ABLATION_GRID row, the run's method name for it or None."""
    out = []
    for _, features, laplacian in ABLATION_GRID:
        found = [n for n in _ablation_aliases(features, laplacian) if data.has(n)]
        out.append(found[0] if found else None)
    return out


def has_ablation_variants(data: RunData) -> bool:
    return any(m is not None and m != ABLATION_BASE for m in ablation_methods(data))


def table2(data: RunData) -> Table:
    methods = ablation_methods(data)
    reported_by_key = {(features, laplacian): r for features, laplacian, r in rep.TABLE2}
    spec, lead = [], []
    for (_, features, laplacian), method in zip(ABLATION_GRID, methods, strict=True):
        parts = set(features.split("+"))
        reported_row = reported_by_key.get((features, laplacian))
        label = reported_row.label if reported_row else ablation_variant_name(features, laplacian)
        name = ablation_variant_name(features, laplacian)
        spec.append((label, method or name, reported_row, "" if method else "not in this run"))
        lead.append(["✓" if "xyz" in parts else "", "✓" if "gauss" in parts else "",
                     "✓" if "gaussdiff" in parts else "", "✓" if laplacian else ""])
    names = ", ".join(ablation_variant_name(features, laplacian) for _, features, laplacian in ABLATION_GRID)
    notes = [f"Method names: {names}."]
    if not has_ablation_variants(data):
        notes.append("This run holds no ablation variants"
                     + (" (only the full schellingformer)" if methods[-1] else "")
                     + ": the measured columns are n/a; reported numbers only.")
    return _metric_block(data, spec, ["variant", "Coordinates", "Gaussian", "GaussDiff", "Laplacian"], lead,
                         "table2", f"Table 2: SchellingFormer ablation on {data.dataset}", notes)


# ---------------------------------------------------------------- Table 3

TABLE3_CNN = "meshcnn-sphm"
TABLE3_POINT_CNN = "dgcnn-sphm"
TABLE3_CNN_NOTE = (f"CNN row: the suite's {TABLE3_CNN}, the DS-Net-style CNN the paper names (MeshCNN's edge "
                   "convolutions and pooling under the region-aware loss, docs/protocol.md section 7), trained with "
                   "the same loss, training budget and shared extraction as SchellingFormer; its input is the mesh "
                   "simplified to its edge budget with MeshCNN's five edge features, where SchellingFormer takes face "
                   "tokens (normalised centroid xyz, Gaussian curvature and GaussDiff).")
TABLE3_POINT_CNN_NOTE = (f"Point CNN row: the suite's {TABLE3_POINT_CNN} (DGCNN backbone in the SPHM heat-map "
                         "framework) on the same loss and budget but on other inputs (per vertex, normalised xyz "
                         "and the unit vertex normal): it compares backbone plus input, not the backbone alone. The "
                         "paper has no such row.")


def table3(data: RunData) -> Table:
    spec = []
    for row in rep.TABLE3:
        m = row.suite_method
        present = bool(m) and data.has(m)
        spec.append((f"{row.label} ({m})", m, row, "" if present else "not in this run"))
    notes = [TABLE3_CNN_NOTE, TABLE3_POINT_CNN_NOTE, rep.TABLE3_NOTE]
    for method in (TABLE3_CNN, TABLE3_POINT_CNN):
        if not data.has(method):
            notes.append(f"This run holds no {method} row.")
    if not data.has("schellingformer"):
        notes.append("This run holds no SchellingFormer row.")
    return _metric_block(data, spec, ["backbone"], [[] for _ in spec], "table3",
                         f"Table 3: CNN vs Transformer backbone on {data.dataset}", notes)


# ---------------------------------------------------------------- per category


def method_display_order(data: RunData) -> list[str]:
    """Table 1's measured order, then ablation variants."""
    first = [m for _, m, _, _ in table1_rows(data) if m]
    return first + [m for m in data.methods if m not in first]


def per_category(data: RunData, metric: str = "f1") -> Table:
    methods = method_display_order(data)
    res = data.results[data.results["metric"] == metric]
    per_mesh = res.groupby(["method", "category", "mesh_id"])["value"].mean().reset_index()
    cats = sorted(per_mesh["category"].astype(str).unique())
    multi = data.multi_seed
    columns = ["category", "n"]
    for m in methods:
        columns.append(m)
        if multi:
            columns.append(f"{m} sd over seeds")
    rows, records = [], []
    groups = [(c, per_mesh[per_mesh["category"] == c], res[res["category"] == c]) for c in cats]
    groups.append(("all", per_mesh, res))
    for cat, pm, raw in groups:
        means = {m: pm[pm["method"] == m]["value"].mean() for m in methods}
        means = {m: (None if pd.isna(v) else float(v)) for m, v in means.items()}
        valid = {m: v for m, v in means.items() if v is not None}
        spread = max(valid.values()) - min(valid.values()) if valid else 0.0
        best_v = (max if HIGHER_IS_BETTER.get(metric, True) else min)(valid.values()) \
            if len(valid) > 1 and spread > 1e-12 else None
        n = int(pm["mesh_id"].nunique())
        cells, record = [Cell(cat), Cell(str(n))], {"category": cat, "n": n}
        for m in methods:
            v = means[m]
            cells.append(Cell(fmt(v, DIGITS.get(metric, 3)), bold=best_v is not None and v is not None
                              and abs(v - best_v) <= 1e-12))
            record[m] = v
            if multi:
                seed_means = raw[raw["method"] == m].groupby("seed")["value"].mean()
                sd = float(seed_means.std(ddof=1)) if len(seed_means) > 1 else None
                cells.append(Cell(fmt(sd, DIGITS.get(metric, 3), missing=DASH)))
                record[f"{m}_sd_seeds"] = sd
        rows.append(cells)
        records.append(record)
    notes = [f"Mean {LABELS.get(metric, metric)} over the test meshes of each category (n meshes); 'all': over "
             "every test mesh; bold: best method per row."]
    return Table(name="per_category", title=f"Per-category {LABELS.get(metric, metric)} on {data.dataset}",
                 columns=columns, rows=rows, records=records, notes=notes)


def all_tables(data: RunData) -> list[Table]:
    """The paper-style tables (the run's own statistics are in `reports.run_tables`)."""
    return [table1(data), table2(data), table3(data), per_category(data)]
