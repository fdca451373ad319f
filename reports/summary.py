"""Per-method means with 95% bootstrap CIs of a results table's rows, and the Markdown table
`bench run` prints (method | F1 | TPR | FDR | MDE)."""
from __future__ import annotations

import pandas as pd

from metrics.aggregate import bootstrap_mean_ci
from metrics.detection import HIGHER_IS_BETTER

HEADLINE = ("f1", "tpr", "fdr", "mde")


def summarise(results: pd.DataFrame, *, metrics=HEADLINE, n_resamples: int = 2000, seed: int = 0,
              methods_order: list[str] | None = None) -> pd.DataFrame:
    """One row per method: for each metric mean, CI low and high, n (meshes).

    `results` must hold one condition (clean rows, or the rows of one perturbation): rows are
    averaged per mesh id.

    Per-mesh values are first averaged over seeds, then the macro mean over meshes is
    bootstrapped over meshes. MDE is averaged over meshes where it is defined (at least one
    match); `n_mde` says how many.
    """
    out = []
    order = methods_order or list(dict.fromkeys(results["method"]))
    for method in order:
        part = results[results["method"] == method]
        if part.empty:
            continue
        row = {"method": method}
        for metric in metrics:
            values = part[part["metric"] == metric].groupby("mesh_id")["value"].mean().to_numpy()
            if len(values) == 0:
                row.update({metric: None, f"{metric}_low": None, f"{metric}_high": None, f"n_{metric}": 0})
                continue
            s = bootstrap_mean_ci(values=values, n_resamples=n_resamples, seed=seed)
            row.update({metric: s.mean, f"{metric}_low": s.low, f"{metric}_high": s.high, f"n_{metric}": s.n})
        row["seeds"] = int(part["seed"].nunique())
        out.append(row)
    return pd.DataFrame(out)


def arrow(metric: str) -> str:
    return "↑" if HIGHER_IS_BETTER.get(metric, True) else "↓"


def format_cell(mean, low, high, digits: int = 3) -> str:
    if mean is None or pd.isna(mean):
        return "n/a"
    return f"{mean:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def markdown_summary(summary: pd.DataFrame, *, metrics=HEADLINE, digits: int = 3) -> str:
    """Markdown table: method | F1 ↑ | TPR ↑ | FDR ↓ | MDE ↓, each "mean [95% CI]"."""
    header = "| method | " + " | ".join(f"{m.upper()} {arrow(m)}" for m in metrics) + " |"
    lines = [header, "|" + "---|" * (len(metrics) + 1)]
    for _, row in summary.iterrows():
        cells = [format_cell(row[m], row[f"{m}_low"], row[f"{m}_high"], digits) for m in metrics]
        lines.append(f"| {row['method']} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("Mean over test meshes with 95% bootstrap CI; MDE over meshes with at least one match.")
    return "\n".join(lines)
