"""Figures rendered from a stored run folder (matplotlib, Agg backend; never runs a method).

- `f1_vs_tolerance`: F1 against the matching tolerance r (rows ``f1@r=...``), mean over test
  meshes (per-mesh values averaged over seeds first), one line per method.
- `saliency_grid`: stored saliency (``saliency/<method>/seed<k>/<mesh_id>.npy``, min-max
  normalised) on a few test meshes: rows meshes, columns methods, same meshes and viewpoint
  for every method; GT points and predicted points (``units/<unit>.json``) marked.
  Meshes: the first test mesh (sorted id) of each category, categories in sorted order, at
  most `n_meshes`; each mesh is turned into its PCA frame so the fixed camera sees its widest
  side, and drawn within `FIGURE_FACES` faces (`reports.display`: simplified for display,
  cached in the run folder; each point at the drawn surface's nearest point to its vertex).
  The lowest seed of each method is shown.
- `loss_curves`: train/val loss of learned methods from ``models/<method>/seed<k>/train_log.csv``,
  one panel per method; None when the run has none.
- `learning_curves`: validation F1 of every learned method in one axes, one colour per method
  (`method_colours`), one line per seed (the lowest seed solid, others thinner), a dot at each
  unit's best validation round; validation loss instead when no log has ``val_f1`` values;
  None when the run has no logs.

Training logs come in two formats, both read: ``step, epoch, train_loss, val_loss, val_f1, lr,
seconds`` (one row per validation round; ``step`` = optimizer steps so far; ``val_f1`` may be
empty) and the older ``epoch, train_loss, val_loss, lr, seconds``. The x axis is ``step`` when
a log has it, else ``epoch``.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.lines import Line2D

from bench.store import RunStore
from reports.display import RunMeshes
from reports.plotting import draw_stored_panel, method_colours, plt, save_figure
from reports.tables import RunData, method_display_order, report_data

_CURVE = re.compile(r"^f1@r=([0-9.]+)$")
# [suite choice] each mesh panel draws at most this many faces (`reports.display`; None in
# `saliency_grid` draws whole meshes). Measured on real-size meshes in a 2.9-inch panel at
# DPI 120 (348 px): 0.035 s per panel at 3,000 faces against 0.27 s for the whole 51,522-face
# mesh, the largest of the first 60 of the 380-mesh real-size collection, with the same
# silhouette and shading at that size; equal to the page's DISPLAY_FACES, so both share one
# cached display mesh.
FIGURE_FACES = 3000


def _as_data(run) -> RunData:
    return run if isinstance(run, RunData) else report_data(run)


def _run_method_order(run) -> list[str]:
    """The run's display order of methods, [] when `run` is a folder without results."""
    if isinstance(run, RunData):
        return method_display_order(run)
    try:
        return method_display_order(report_data(run))
    except (OSError, ValueError, KeyError):
        return []


# ---------------------------------------------------------------- F1 vs r


def tolerance_curve(data: RunData) -> pd.DataFrame:
    """DataFrame: method, r, f1 (mean over test meshes)."""
    res = data.results
    res = res[res["metric"].str.match(_CURVE)]
    if res.empty:
        return pd.DataFrame(columns=["method", "r", "f1"])
    per_mesh = res.groupby(["method", "metric", "mesh_id"])["value"].mean().reset_index()
    curve = per_mesh.groupby(["method", "metric"])["value"].mean().reset_index()
    curve["r"] = curve["metric"].str.extract(_CURVE)[0].astype(float)
    return curve.rename(columns={"value": "f1"})[["method", "r", "f1"]].sort_values(["method", "r"])


def f1_vs_tolerance(run, out_path: str | Path) -> Path | None:
    data = _as_data(run)
    curve = tolerance_curve(data)
    if curve.empty:
        return None
    fig, ax = plt.subplots(figsize=(7, 4.5))
    colours = method_colours(method_display_order(data))
    for method in colours:
        part = curve[curve["method"] == method]
        if len(part):
            ax.plot(part["r"], part["f1"], marker="o", ms=3.5, label=method, color=colours[method])
    r0 = data.config.get("eval", {}).get("tolerance")
    if r0 is not None:
        ax.axvline(float(r0), color="grey", ls=":", lw=1)
        ax.text(float(r0), 0.02, f" default r = {float(r0):g}", color="grey", fontsize=8, va="bottom")
    ax.set_xlabel("matching tolerance r (geodesic distance / √area)")
    ax.set_ylabel("mean F1 over test meshes")
    ax.set_ylim(0, 1)
    ax.set_title(f"F1 against tolerance r ({data.dataset}, {data.results['mesh_id'].nunique()} test meshes)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    return save_figure(fig, out_path)


# ---------------------------------------------------------------- saliency grid


def choose_meshes(data: RunData, n_meshes: int = 3) -> list[tuple[str, str]]:
    """(mesh_id, category): the first test mesh of each category, sorted categories, at most n."""
    pairs = data.results[["mesh_id", "category"]].drop_duplicates()
    pairs = pairs.astype(str).sort_values(["category", "mesh_id"])
    firsts = pairs.groupby("category", sort=True).head(1)
    chosen = list(firsts.itertuples(index=False, name=None))
    if len(chosen) < n_meshes:  # fewer categories than meshes wanted: fill in sorted order
        rest = [p for p in pairs.itertuples(index=False, name=None) if p not in chosen]
        chosen += rest[: n_meshes - len(chosen)]
    return chosen[:n_meshes]


def _unit_points(data: RunData, method: str, seed: int) -> dict:
    store = RunStore(data.root)
    return (store.read_unit(store.unit_name(method, seed)) or {}).get("predicted_points", {})


def saliency_grid(run, out_path: str | Path, *, n_meshes: int = 3, samples: dict | None = None,
                  cache_dir: str | Path | None = None, max_methods: int = 12, max_faces: int | None = FIGURE_FACES,
                  meshes: RunMeshes | None = None) -> Path | None:
    """Grid figure (rows meshes, columns methods) of stored saliency; None when nothing to draw.

    Each mesh is drawn within `max_faces` faces (`reports.display`; None: whole), from `meshes`
    (the report's shared meshes and display cache) or else rebuilt here."""
    data = _as_data(run)
    methods = [m for m in method_display_order(data) if RunStore(data.root).has_maps(m)][:max_methods]
    chosen = choose_meshes(data, n_meshes)
    if not methods or not chosen:
        return None
    if meshes is None:
        meshes = RunMeshes(data, cache_dir=cache_dir)
    if samples is None:
        samples = meshes.samples([m for m, _ in chosen])
    chosen = [(m, c) for m, c in chosen if m in samples]
    if not chosen:
        return None
    seeds = {m: int(data.results[data.results["method"] == m]["seed"].min()) for m in methods}
    unit_points = {m: _unit_points(data, m, seeds[m]) for m in methods}
    cmap = plt.get_cmap("viridis")
    fig = plt.figure(figsize=(2.9 * len(methods) + 0.8, 2.9 * len(chosen) + 0.9))
    for i, (mesh_id, category) in enumerate(chosen):
        sample = samples[mesh_id]
        shown = meshes.display(mesh_id, sample.mesh, max_faces)
        for j, method in enumerate(methods):
            ax = fig.add_subplot(len(chosen), len(methods), i * len(methods) + j + 1, projection="3d")
            pred = np.asarray(unit_points[method].get(mesh_id, []), dtype=np.int64)
            if not draw_stored_panel(ax, data.root, method, seeds[method], mesh_id, sample, shown, pred, cmap,
                                     missing_title=f"{method}\n(no saliency stored)", fontsize=8):
                continue
            title = f"{method} | {mesh_id}" if i == 0 else mesh_id
            ax.set_title(f"{title}\nGT {len(sample.gt_points)}, predicted {len(pred)}", fontsize=8)
            if j == 0:
                ax.text2D(-0.08, 0.5, category, transform=ax.transAxes, rotation=90, va="center", fontsize=10)
    handles = [Line2D([], [], ls="", marker="o", color="red", markeredgecolor="white", ms=8, label="ground truth"),
               Line2D([], [], ls="", marker="x", color="cyan", mew=2, ms=8, label="predicted (chosen t, d)")]
    fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=9, frameon=False)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, 1))
    cax = fig.add_axes([0.93, 0.2, 0.012, 0.6])
    fig.colorbar(sm, cax=cax, label="saliency (min-max normalised)")
    fig.suptitle(f"Stored saliency on {len(chosen)} test meshes ({data.dataset}); columns: methods", fontsize=11)
    fig.subplots_adjust(left=0.04, right=0.91, top=0.9, bottom=0.07, wspace=0.02, hspace=0.12)
    return save_figure(fig, out_path)


# ---------------------------------------------------------------- training curves


def training_logs(run_dir: str | Path) -> list[tuple[str, int, pd.DataFrame]]:
    """(method, seed, log) per readable ``models/<method>/seed<k>/train_log.csv`` with rows, sorted by path."""
    out = []
    for path in sorted(Path(run_dir).glob("models/*/seed*/train_log.csv")):
        try:
            log = pd.read_csv(path)
            seed = int(path.parent.name.removeprefix("seed"))
        except (OSError, ValueError, pd.errors.ParserError, pd.errors.EmptyDataError):
            continue
        if ("step" in log or "epoch" in log) and "train_loss" in log and len(log):
            out.append((path.parent.parent.name, seed, log))
    return out


def log_x(log: pd.DataFrame) -> tuple[np.ndarray, str]:
    """(x values (R,), axis kind): optimizer steps when the log has them, else epochs."""
    if "step" in log and log["step"].notna().any():
        return log["step"].to_numpy(dtype=float), "step"
    return log["epoch"].to_numpy(dtype=float), "epoch"


def _x_label(kinds: set[str]) -> str:
    if kinds == {"step"}:
        return "optimizer step"
    if kinds == {"epoch"}:
        return "epoch"
    return "optimizer step (epoch for logs without steps)"


def _has_values(log: pd.DataFrame, column: str) -> bool:
    return column in log and pd.to_numeric(log[column], errors="coerce").notna().any()


def learning_quantity(logs: list[tuple[str, int, pd.DataFrame]]) -> str | None:
    """The column `learning_curves` plots: val_f1 when any log has values, else val_loss, else train_loss."""
    for column in ("val_f1", "val_loss", "train_loss"):
        if any(_has_values(log, column) for _, _, log in logs):
            return column
    return None


_QUANTITY_LABEL = {"val_f1": "validation F1 (best extraction cell)", "val_loss": "validation loss",
                   "train_loss": "training loss"}


def loss_curves(run, out_path: str | Path) -> Path | None:
    """One panel per learned method (losses differ in scale between methods); None when no logs."""
    root = run.root if isinstance(run, RunData) else Path(run)
    logs = training_logs(root)
    if not logs:
        return None
    methods = list(dict.fromkeys(m for m, _, _ in logs))
    ncols = min(3, len(methods))
    nrows = -(-len(methods) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.6 * ncols, 3.6 * nrows), squeeze=False)
    for ax, method in zip(axes.flat, methods, strict=False):  # the grid may have spare panels (turned off below)
        runs = [(seed, log) for m, seed, log in logs if m == method]
        kinds = set()
        for k, (seed, log) in enumerate(runs):
            colour = f"C{k % 10}"
            x, kind = log_x(log)
            kinds.add(kind)
            ax.plot(x, log["train_loss"], color=colour, label=f"seed {seed} train")
            if _has_values(log, "val_loss"):
                ax.plot(x, log["val_loss"], color=colour, ls="--", label=f"seed {seed} val")
        values = np.concatenate([log[[c for c in ("train_loss", "val_loss") if c in log]].to_numpy(dtype=float).ravel()
                                 for _, log in runs])
        values = values[np.isfinite(values)]
        if len(values) and (values > 0).all() and values.max() / values.min() > 20:
            ax.set_yscale("log")
        ax.set_title(method, fontsize=10)
        ax.set_xlabel(_x_label(kinds))
        ax.set_ylabel("loss")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    for ax in list(axes.flat)[len(methods):]:
        ax.set_axis_off()
    fig.suptitle("Training curves of learned methods (solid: train, dashed: validation)", fontsize=11)
    fig.tight_layout()
    return save_figure(fig, out_path)


def learning_curves(run, out_path: str | Path) -> Path | None:
    """Validation F1 (or loss, see the module docstring) of every learned method against steps; None without logs."""
    root = run.root if isinstance(run, RunData) else Path(run)
    logs = training_logs(root)
    quantity = learning_quantity(logs)
    if quantity is None:
        return None
    higher_is_better = quantity == "val_f1"
    methods = list(dict.fromkeys(m for m, _, _ in logs))
    colours = method_colours([m for m in _run_method_order(run) if m in methods] + methods)
    first_seed = {m: min(s for mm, s, _ in logs if mm == m) for m in methods}
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    kinds, drawn = set(), []
    for method, seed, log in logs:
        if not _has_values(log, quantity):
            continue
        x, kind = log_x(log)
        y = pd.to_numeric(log[quantity], errors="coerce").to_numpy(dtype=float)
        keep = np.isfinite(x) & np.isfinite(y)
        if not keep.any():
            continue
        x, y = x[keep], y[keep]
        kinds.add(kind)
        main = seed == first_seed[method]
        ax.plot(x, y, color=colours[method], lw=1.8 if main else 0.9, alpha=1.0 if main else 0.55)
        best = int(np.argmax(y) if higher_is_better else np.argmin(y))
        ax.plot([x[best]], [y[best]], ls="", marker="o", ms=6 if main else 4.5, color=colours[method],
                markeredgecolor="black", markeredgewidth=0.6, alpha=1.0 if main else 0.7)
        drawn.append(method)
    if not drawn:
        plt.close(fig)
        return None
    handles = [Line2D([], [], color=colours[m], lw=1.8, label=m) for m in dict.fromkeys(drawn)]
    handles += [Line2D([], [], color="grey", lw=1.8, label="lowest seed"),
                Line2D([], [], color="grey", lw=0.9, alpha=0.55, label="other seeds"),
                Line2D([], [], ls="", marker="o", color="grey", markeredgecolor="black",
                       label="best validation round")]
    ax.legend(handles=handles, fontsize=8, loc="best")
    ax.set_xlabel(_x_label(kinds))
    ax.set_ylabel(_QUANTITY_LABEL[quantity])
    if higher_is_better:
        ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    title = f"Learning curves: {_QUANTITY_LABEL[quantity]} of learned methods"
    missing = [m for m in methods if m not in drawn]
    if missing:
        title += f"\n(no {quantity} logged: {', '.join(missing)})"
    ax.set_title(title, fontsize=11)
    fig.tight_layout()
    return save_figure(fig, out_path)


# ---------------------------------------------------------------- tuning grids


def _parse_cell(key: str) -> tuple[float, float]:
    t, d = key.split(",")
    return float(t.removeprefix("t=")), float(d.removeprefix("d="))


def tuning_grids(run, out_path: str | Path, *, max_units: int = 15) -> Path | None:
    """Tuning-split mean F1 over each unit's (t, d) grid (the lowest seed of each method), the
    chosen cell boxed, hard-bound choices titled; None when no unit recorded its grid."""
    data = _as_data(run)
    units = data.record.units
    chosen = []
    for method in method_display_order(data):
        mine = sorted((rec for rec in units.values() if rec.method == method and rec.extraction.get("grid_f1")),
                      key=lambda rec: -1 if rec.seed is None else rec.seed)
        if mine:
            chosen.append(mine[0])
    chosen = chosen[:max_units]
    if not chosen:
        return None
    cols = min(5, len(chosen))
    rows = int(np.ceil(len(chosen) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.3 * cols, 2.9 * rows + 0.5), squeeze=False)
    for ax, rec in zip(axes.flat, chosen, strict=False):  # the grid may have spare panels (turned off below)
        ext = rec.extraction
        cells = {_parse_cell(k): v for k, v in ext["grid_f1"].items()}
        ts, ds = sorted({t for t, _ in cells}), sorted({d for _, d in cells})
        grid = np.full((len(ds), len(ts)), np.nan)
        for (t, d), v in cells.items():
            grid[ds.index(d), ts.index(t)] = v
        image = ax.imshow(grid, origin="lower", cmap="magma", aspect="auto")
        fig.colorbar(image, ax=ax, fraction=0.046, pad=0.03)
        ax.set_xticks(range(len(ts)), [f"{t:g}" for t in ts], fontsize=6, rotation=90)
        ax.set_yticks(range(len(ds)), [f"{d:g}" for d in ds], fontsize=6)
        ct, cd = ts.index(ext["top_percent"]), ds.index(ext["min_separation"])
        ax.add_patch(plt.Rectangle((ct - 0.5, cd - 0.5), 1, 1, fill=False, edgecolor="cyan", linewidth=2))
        bound = " (on a hard bound)" if ext.get("on_hard_bound") else ""
        grown = ext.get("grid_extensions", 0)
        ax.set_title(f"{rec.method}: t={ext['top_percent']:g}%, d={ext['min_separation']:g}{bound}\n"
                     f"tuning F1 {ext['tune_f1']:.3f}, grid grown {grown}x", fontsize=7)
        ax.set_xlabel("t (%)", fontsize=7)
        ax.set_ylabel("d (x normaliser)", fontsize=7)
    for ax in list(axes.flat)[len(chosen):]:
        ax.set_axis_off()
    fig.suptitle("Tuning-split mean F1 over each method's (t, d) grid; box: the chosen cell", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    return save_figure(fig, out_path)
