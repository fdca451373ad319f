"""The neighbouring benchmarks' scores as report tables and figures (docs/protocols.md).

- `protocols_table`: per method, the mean over test meshes (seeds averaged per mesh first) and
  95% bootstrap CI of per-mesh AP (KeypointNet's ranked labelling), matched and KeypointNet IoU,
  the Dutagaci errors at the run's tolerance, and saliency AUC/NSS/CC against the GT distribution.
- `keypointnet_map_table`: KeypointNet's own mAP: per category, every test mesh's detections
  ranked together by score (the unit records' ``ranked_detections``), VOC AP of the pooled list,
  then the mean over categories; per seed, then averaged over seeds.
- `iou_vs_threshold`: mean IoU against the geodesic threshold 0-0.10, matched and unmatched panels.
- `repeatability_table` / `repeatability_curves`: robustness runs, repeatability of the clean
  detections at the strongest level of each perturbation kind, over radius and keypoint count.
Everything is read from results.csv and the unit records; nothing is recomputed.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd

from reports.summary import summarise
from reports.table_model import NA, Cell, Table, fmt
from reports.tables import RunData, method_display_order

_IOU = re.compile(r"^iou_(matched|unmatched)@r=([0-9.]+)$")
_REPEAT_R = re.compile(r"^repeatability@r=([0-9.]+)$")
_REPEAT_K = re.compile(r"^repeatability@k=([0-9]+)$")


def protocol_columns(tolerance: float, metrics) -> list[tuple[str, str, bool]]:
    """(metric, header, higher is better) of the columns the run's rows can fill."""
    r = f"{tolerance:.2f}"
    wanted = [(f"ap@r={r}", f"mAP@{r} ↑", True), (f"iou_matched@r={r}", f"IoU matched@{r} ↑", True),
              (f"iou_unmatched@r={r}", f"IoU KeypointNet@{r} ↑", True), (f"fne@r={r}", f"FNE@{r} ↓", False),
              (f"fpe@r={r}", f"FPE@{r} ↓", False), (f"wme@r={r}", f"WME@{r} ↓", False),
              ("saliency_auc", "AUC ↑", True), ("saliency_nss", "NSS ↑", True), ("saliency_cc", "CC ↑", True)]
    present = set(metrics)
    return [c for c in wanted if c[0] in present]


def protocols_table(data: RunData) -> Table | None:
    """None when the run holds none of these rows (written before they existed: `bench rescore`)."""
    tolerance = float(data.config.get("eval", {}).get("tolerance", 0.05))
    columns = protocol_columns(tolerance, data.results["metric"].unique())
    if not columns:
        return None
    methods = method_display_order(data)
    summary = summarise(data.results, metrics=[c[0] for c in columns], methods_order=methods,
                        **data.bootstrap).set_index("method")
    best = {}
    for metric, _, higher in columns:
        values = summary[metric].dropna()
        if len(values):
            best[metric] = values.max() if higher else values.min()
    rows, records = [], []
    for method in summary.index:
        row, record = [Cell(method)], {"method": method}
        for metric, _, _ in columns:
            mean, low, high = (summary.loc[method, k] for k in (metric, f"{metric}_low", f"{metric}_high"))
            if mean is None or pd.isna(mean):
                row.append(Cell(NA))
            else:
                row.append(Cell(f"{fmt(mean, 3)} [{fmt(low, 3)}, {fmt(high, 3)}]", bold=bool(mean == best.get(metric))))
            record.update({metric: mean, f"{metric}_low": low, f"{metric}_high": high})
        rows.append(row)
        records.append(record)
    notes = ["mAP: per-mesh VOC all-point AP of the extracted points ranked by saliency, each claiming its "
             "nearest GT point within r if unclaimed (KeypointNet's labelling), averaged over meshes (KeypointNet "
             "pools a class's detections instead). IoU matched: one-to-one TP / (|pred| + |GT| - TP); IoU "
             "KeypointNet: (|GT| - FN) / (|GT| + FP), unmatched. FNE / FPE (/ WME, where votes exist): Dutagaci "
             "et al. 2012 at radius r. AUC / NSS / CC: the stored map against the GT vertices / distribution "
             "(the dataset's heat map or the suite's, sigma 0.03 √area). Mean [95% bootstrap CI] over test meshes."]
    return Table("protocols", "Other benchmarks' protocols on the same maps", ["method", *[c[1] for c in columns]],
                 rows, records, notes)


def class_pooled_ap(record: dict, meshes: pd.DataFrame) -> dict[str, float]:
    """{category: KeypointNet's pooled AP} of one unit record over `meshes` (mesh_id, category,
    n_gt); categories whose meshes lack ranked detections or GT are left out."""
    from metrics.ranked import pooled_average_precision

    ranked = record.get("ranked_detections", {})
    out = {}
    for category, part in meshes.groupby("category", sort=True):
        part = part[part["n_gt"] > 0]
        if part.empty or not all(m in ranked for m in part["mesh_id"]):
            continue
        out[category] = pooled_average_precision(scores=[ranked[m]["scores"] for m in part["mesh_id"]],
                                                 true_positives=[ranked[m]["hits"] for m in part["mesh_id"]],
                                                 n_gt=part["n_gt"].astype(int).tolist())
    return out


def keypointnet_map_table(data: RunData) -> Table | None:
    """Method x category pooled AP and their mean (KeypointNet's mAP); None when no unit recorded
    ranked detections (points-only units and folders written before them: `bench rescore`)."""
    from bench.store import RunStore

    tolerance = float(data.config.get("eval", {}).get("tolerance", 0.05))
    n_gt = data.results[data.results["metric"] == "n_gt"]
    meshes = n_gt.groupby(["mesh_id", "category"], sort=False)["value"].first().reset_index()
    meshes = meshes.rename(columns={"value": "n_gt"})
    records = RunStore(data.root).unit_records()
    per_method: dict[str, list[dict]] = {}
    for unit, record in records.items():
        if "~" in unit or record.get("method") not in data.methods:
            continue
        pooled = class_pooled_ap(record, meshes)
        if pooled:
            per_method.setdefault(record["method"], []).append(pooled)
    if not per_method:
        return None
    categories = sorted({c for seeds in per_method.values() for p in seeds for c in p})
    rows, records_out = [], []
    for method in [m for m in method_display_order(data) if m in per_method]:
        seeds = per_method[method]
        by_category = {c: float(np.mean([p[c] for p in seeds if c in p])) if any(c in p for p in seeds) else None
                       for c in categories}
        overall = float(np.mean([np.mean(list(p.values())) for p in seeds]))
        rows.append([Cell(method), Cell(fmt(overall, 3)), Cell(str(len(seeds))),
                     *[Cell(fmt(by_category[c], 3)) for c in categories]])
        records_out.append({"method": method, "map": overall, "seeds": len(seeds), **by_category})
    best = max(r["map"] for r in records_out)
    for row, record in zip(rows, records_out, strict=True):
        row[1].bold = record["map"] == best
    return Table("keypointnet_map", f"KeypointNet mAP (class-pooled) at r = {tolerance:g}",
                 ["method", "mAP ↑", "seeds", *categories], rows, records_out,
                 [f"Per category, every test mesh's extracted points ranked together by min-max normalised saliency, "
                  f"each claiming its nearest GT point within r = {tolerance:g} if unclaimed; VOC all-point AP of the "
                  "pooled ranking (KeypointNet's eval_map); mAP: the mean over categories, per seed, averaged over "
                  "seeds. No CI: the pooled AP is one number per category."])


def iou_curve_frame(data: RunData) -> pd.DataFrame:
    """DataFrame: method, form ("matched" | "unmatched"), r, iou (mean over test meshes)."""
    res = data.results[data.results["metric"].str.match(_IOU)]
    if res.empty:
        return pd.DataFrame(columns=["method", "form", "r", "iou"])
    per_mesh = res.groupby(["method", "metric", "mesh_id"])["value"].mean().reset_index()
    curve = per_mesh.groupby(["method", "metric"])["value"].mean().reset_index()
    parts = curve["metric"].str.extract(_IOU)
    curve["form"], curve["r"] = parts[0], parts[1].astype(float)
    return curve.rename(columns={"value": "iou"})[["method", "form", "r", "iou"]].sort_values(["method", "r"])


def iou_vs_threshold(data: RunData, out_path: str | Path) -> Path | None:
    """Matched and KeypointNet IoU against the threshold, one line per method; None without rows."""
    from reports.plotting import method_colours, plt, save_figure

    curve = iou_curve_frame(data)
    if curve.empty:
        return None
    colours = method_colours(method_display_order(data))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for ax, form, title in zip(axes, ("matched", "unmatched"), ("one-to-one (matched)", "KeypointNet (unmatched)"),
                               strict=True):
        for method, colour in colours.items():
            part = curve[(curve["method"] == method) & (curve["form"] == form)]
            if len(part):
                ax.plot(part["r"], part["iou"], marker="o", ms=3, label=method, color=colour)
        ax.set_title(f"IoU, {title}")
        ax.set_xlabel("geodesic threshold (distance / √area)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("mean IoU over test meshes")
    axes[0].set_ylim(0, 1)
    axes[1].legend(fontsize=7, loc="upper left")
    fig.suptitle(f"IoU against threshold ({data.dataset}, {data.results['mesh_id'].nunique()} test meshes)")
    fig.tight_layout()
    return save_figure(fig, out_path)


def _repeat_rows(results: pd.DataFrame, pattern) -> pd.DataFrame:
    """(method, perturbation, x, value): means over test meshes (seeds averaged per mesh first)."""
    part = results[results["metric"].str.match(pattern)]
    if "split" in part:
        part = part[part["split"] == "test"]
    if part.empty:
        return pd.DataFrame(columns=["method", "perturbation", "x", "value"])
    per_mesh = part.groupby(["method", "perturbation", "metric", "mesh_id"], sort=False)["value"].mean().reset_index()
    mean = per_mesh.groupby(["method", "perturbation", "metric"], sort=False)["value"].mean().reset_index()
    mean["x"] = mean["metric"].str.extract(pattern)[0].astype(float)
    return mean[["method", "perturbation", "x", "value"]]


def repeatability_table(results: pd.DataFrame, *, tolerance: float, methods: list[str] | None = None,
                        n_resamples: int = 2000, seed: int = 0) -> Table | None:
    """Repeatability at r = the run's tolerance, method x strongest level of each kind."""
    from reports.robustness_figures import strongest_levels

    metric = f"repeatability@r={tolerance:.2f}"
    part = results[results["metric"] == metric]
    if part.empty:
        return None
    levels = strongest_levels(set(part["perturbation"]))
    order = [m for m in (methods or list(dict.fromkeys(part["method"]))) if (part["method"] == m).any()]
    rows, records = [], []
    for method in order:
        row, record = [Cell(method)], {"method": method}
        for label in levels:
            cell = part[(part["method"] == method) & (part["perturbation"] == label)]
            if cell.empty:
                row.append(Cell(NA))
                continue
            s = summarise(cell, metrics=[metric], n_resamples=n_resamples, seed=seed).iloc[0]
            row.append(Cell(f"{fmt(s[metric], 3)} [{fmt(s[f'{metric}_low'], 3)}, {fmt(s[f'{metric}_high'], 3)}]"))
            record.update({label: s[metric], f"{label}_low": s[f"{metric}_low"], f"{label}_high": s[f"{metric}_high"]})
        rows.append(row)
        records.append(record)
    return Table("repeatability", f"Repeatability at r = {tolerance:g}", ["method", *levels], rows, records,
                 [f"Share of each clean detection found again within r = {tolerance:g} (geodesic, on the perturbed "
                  "mesh) among the detections made on the perturbed copy, the clean ones carried through the "
                  "perturbation's vertex map (USIP's repeatability); one lost in a hole counts as not repeated. "
                  "Mean [95% bootstrap CI] over test meshes."])


def repeatability_curves(results: pd.DataFrame, out_path: str | Path, *, methods: list[str] | None = None,
                         tolerance: float = 0.05) -> Path | None:
    """Top row: repeatability against radius; bottom: against keypoint count at r = tolerance;
    one column per kind at its strongest level, one line per method. None without rows."""
    from reports.plotting import method_colours, plt, save_figure
    from reports.robustness_figures import strongest_levels

    by_r, by_k = _repeat_rows(results, _REPEAT_R), _repeat_rows(results, _REPEAT_K)
    if by_r.empty:
        return None
    levels = strongest_levels(set(by_r["perturbation"]))
    order = [m for m in (methods or list(dict.fromkeys(by_r["method"]))) if (by_r["method"] == m).any()]
    colours = method_colours(order)
    fig, axes = plt.subplots(2, len(levels), figsize=(3.6 * len(levels) + 0.8, 6.4), squeeze=False, sharey=True)
    for col, label in enumerate(levels):
        for row, (frame, xlabel) in enumerate(((by_r, "radius r (× √area)"),
                                               (by_k, f"keypoints k (r = {tolerance:g})"))):
            ax = axes[row, col]
            for method in order:
                part = frame[(frame["method"] == method) & (frame["perturbation"] == label)].sort_values("x")
                if len(part):
                    ax.plot(part["x"], part["value"], marker="o", ms=3, color=colours[method], label=method)
            if row == 1 and len(frame):
                ax.set_xscale("log", base=2)
            ax.set_title(label, fontsize=9)
            ax.set_xlabel(xlabel, fontsize=8)
            ax.set_ylim(0, 1.02)
            ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("repeatability")
    axes[1, 0].set_ylabel("repeatability")
    axes[0, -1].legend(fontsize=6, loc="lower right")
    fig.suptitle("Repeatability of the clean detections under perturbation")
    fig.tight_layout()
    return save_figure(fig, out_path)
