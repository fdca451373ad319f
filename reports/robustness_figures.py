"""Figures of the robustness axis, from stored results and maps only.

- `f1_vs_strength`: mean test F1 against perturbation strength, one panel per kind, one line
  per method (`plotting.method_colours`), the clean F1 drawn at the kind's identity level
  (noise, remesh, rotate, holes: 0; decimate, refine: 1).
- `perturbation_grid`: one test mesh (the first of `figures.choose_meshes`) under the
  strongest level of each kind: rows methods, columns clean + kinds; stored saliency,
  GT (transferred) and predicted points. The perturbed meshes are rebuilt with
  `shapes.perturb` (cached), never by running a method.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from bench.store import RunStore
from reports.display import RunMeshes
from reports.figures import FIGURE_FACES, choose_meshes
from reports.plotting import draw_stored_panel, method_colours, plt, save_figure
from reports.robustness import CLEAN, level_stats, perturbation_order
from shapes.perturb import KINDS, SEPARATOR, Perturbation

IDENTITY_LEVEL = {"noise": 0.0, "noise3d": 0.0, "decimate": 1.0, "refine": 1.0, "remesh": 0.0, "rotate": 0.0,
                  "holes": 0.0}


def f1_vs_strength(results: pd.DataFrame, out_path: str | Path, *, methods: list[str] | None = None,
                   n_resamples: int = 2000, seed: int = 0) -> Path | None:
    """One panel per perturbation kind of the run; None when the run has no perturbed rows."""
    stats = level_stats(results, n_resamples=n_resamples, seed=seed)
    if not stats:
        return None
    kinds = [k for k in KINDS if any(s.kind == k for s in stats)]
    order = methods or list(dict.fromkeys(s.method for s in stats))
    colours = method_colours(order)
    cols = min(3, len(kinds))
    rows = int(np.ceil(len(kinds) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.4 * cols, 3.4 * rows + 0.6), squeeze=False)
    for ax, kind in zip(axes.flat, kinds, strict=False):  # the grid may have spare panels (turned off below)
        for method in order:
            mine = sorted((s for s in stats if s.method == method and s.kind == kind), key=lambda s: s.level)
            if not mine:
                continue
            x = [s.level for s in mine]
            y = [s.f1 for s in mine]
            low = [s.f1_low for s in mine]
            high = [s.f1_high for s in mine]
            x, y = [IDENTITY_LEVEL[kind], *x], [mine[0].clean_f1, *y]
            low, high = [mine[0].clean_low, *low], [mine[0].clean_high, *high]
            order_x = np.argsort(x)
            x, y = np.asarray(x)[order_x], np.asarray(y)[order_x]
            low, high = np.asarray(low)[order_x], np.asarray(high)[order_x]
            ax.plot(x, y, marker="o", ms=4, color=colours[method], label=method)
            ax.fill_between(x, low, high, color=colours[method], alpha=0.12, lw=0)
        ax.set_title(f"{kind}: {KINDS[kind][1]}", fontsize=9)
        ax.set_xlabel("level" + (" (fraction kept; right = stronger)" if kind == "decimate" else ""), fontsize=8)
        if kind == "decimate":
            ax.invert_xaxis()
        ax.set_ylabel("test F1", fontsize=8)
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(kinds):]:
        ax.set_axis_off()
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(5, len(labels)), fontsize=8, frameon=False)
    fig.suptitle("Test F1 against perturbation strength (trained and tuned on clean data; band: 95% CI)",
                 fontsize=10)
    fig.tight_layout(rect=(0, 0.08 + 0.02 * (len(labels) > 5), 1, 0.95))
    return save_figure(fig, out_path)


def strongest_levels(labels) -> list[str]:
    """The strongest level of each kind among kind@level labels, in KINDS order."""
    chosen: dict[str, str] = {}
    for label in perturbation_order(labels):
        chosen[Perturbation.from_label(label).kind] = label  # perturbation_order is weak to strong
    return list(chosen.values())


def _points(root: Path, unit: str, mesh_id: str) -> np.ndarray:
    record = RunStore(root).read_unit(unit)
    if record is None:
        return np.zeros(0, dtype=np.int64)
    return np.asarray(record.get("predicted_points", {}).get(mesh_id, []), dtype=np.int64)


def perturbation_grid(data, results: pd.DataFrame, out_path: str | Path, *, cache_dir=None,
                      max_methods: int = 10, max_faces: int | None = FIGURE_FACES,
                      meshes: RunMeshes | None = None) -> Path | None:
    """Rows methods, columns clean + the strongest level of each kind, on one test mesh; each
    mesh drawn within `max_faces` faces (`reports.display`; None: whole), from `meshes` (the
    report's shared meshes and display cache) or else rebuilt here."""
    from bench.cache import GeometryCache
    from shapes.perturb import perturb_sample

    labels = strongest_levels(set(results["perturbation"]) - {CLEAN})
    chosen = choose_meshes(data, 1)
    if not labels or not chosen:
        return None
    mesh_id = chosen[0][0]
    meshes = meshes or RunMeshes(data, cache_dir=cache_dir)
    samples = meshes.samples([mesh_id])
    if mesh_id not in samples:
        return None
    cache = GeometryCache(cache_dir) if cache_dir else GeometryCache()
    seed = int((data.record.robustness or {}).get("seed", 0))
    columns = [(CLEAN, samples[mesh_id])]
    columns += [(label, perturb_sample(samples[mesh_id], Perturbation.from_label(label), seed, cache).sample)
                for label in labels]
    methods = [m for m in data.methods if RunStore(data.root).has_maps(m)][:max_methods]
    seeds = {m: int(results[results["method"] == m]["seed"].min()) for m in methods}
    cmap = plt.get_cmap("viridis")
    fig = plt.figure(figsize=(2.4 * len(columns) + 0.6, 2.4 * len(methods) + 0.8))
    for i, method in enumerate(methods):
        for j, (label, sample) in enumerate(columns):
            ax = fig.add_subplot(len(methods), len(columns), i * len(columns) + j + 1, projection="3d")
            stored_id = mesh_id if label == CLEAN else f"{mesh_id}{SEPARATOR}{label}"
            unit = f"{method}__seed{seeds[method]}" + ("" if label == CLEAN else f"{SEPARATOR}{label}")
            if not draw_stored_panel(ax, data.root, method, seeds[method], stored_id, sample,
                                     meshes.display(stored_id, sample.mesh, max_faces),
                                     _points(data.root, unit, mesh_id), cmap,
                                     missing_title=f"{method} | {label}\n(no saliency stored)", fontsize=7):
                continue
            ax.set_title(f"{label}" if i == 0 else "", fontsize=8)
            if j == 0:
                ax.text2D(-0.1, 0.5, method, transform=ax.transAxes, rotation=90, va="center", fontsize=8)
    fig.suptitle(f"{mesh_id} under the strongest level of each perturbation (red: GT carried across; cyan: "
                 f"predicted at the clean (t, d))", fontsize=9)
    fig.subplots_adjust(left=0.04, right=0.99, top=0.93, bottom=0.02, wspace=0.02, hspace=0.08)
    return save_figure(fig, out_path)
