"""`write_report(run_dir)`: RUN_DIR/report/ with every table (md, tex, csv), the figures and
report.md, one page that shows it all with the run's provenance. Reads stored results only.
"""
from __future__ import annotations

import json
import sys
from functools import partial
from pathlib import Path

from reports import figures
from reports.display import RunMeshes
from reports.protocol_tables import (
    iou_vs_threshold,
    keypointnet_map_table,
    protocols_table,
    repeatability_curves,
    repeatability_table,
)
from reports.run_history import history, seeds_shown, seeds_text
from reports.run_tables import paired_table, training_table
from reports.tables import (
    NA,
    TABLE3_CNN,
    TABLE3_POINT_CNN,
    Table,
    has_ablation_variants,
    per_category,
    report_data,
    table1,
    table2,
    table3,
)
from shapes.catalog import recorded_dataset


def _fmt_seconds(v) -> str:
    if v is None:
        return NA
    v = float(v)
    return f"{v * 1000:.1f} ms" if v < 1 else f"{v:.1f} s"


def _provenance_section(data) -> list[str]:
    record, cfg = data.record, data.config
    prov = record.provenance
    git = prov.get("git", {})
    split = record.split
    ev = record.eval_config
    commands = history(record)
    lines = ["## Provenance", "",
             "| field | value |", "|:---|:---|",
             f"| commit | `{git.get('commit') or NA}` |",
             f"| dirty working tree | {git.get('dirty') if git.get('dirty') is not None else NA} |",
             f"| command (this record's first) | `{prov.get('command') or NA}` |",
             f"| commands that wrote the folder | {len(commands)} (History below) |",
             f"| started (UTC) | {prov.get('started_utc') or NA} |",
             f"| resumed from | {prov.get('resumed_from') or '–'} |",
             f"| status | {record.status or NA} |",
             f"| python / platform | {prov.get('python', NA)} / {prov.get('platform', NA)} |",
             f"| dataset | {recorded_dataset(cfg.get('dataset', NA))}"
             + (f" (n_shapes {cfg.get('n_shapes')}, data seed {cfg.get('data_seed')})"
                if str(cfg.get("dataset")).startswith("synthetic") else f" ({cfg.get('data_root') or NA})") + " |",
             f"| split | {split.get('n_train', NA)} train"
             + (f" ({split['n_fit']} fitted + {split['n_tune']} tuning split, shared by every method and seed)"
                if "n_tune" in split else "")
             + f" / {split.get('n_test', NA)} test "
             f"(split seed {split.get('seed', cfg.get('split_seed', NA))}"
             + (f", limit {cfg['limit']} per category" if cfg.get("limit") else "") + ") |",
             f"| method seeds (of the rows shown) | {seeds_text(seeds_shown(data.results, data.methods))} |",
             f"| profile (learned) | {cfg.get('profile', NA)} |",
             f"| metric | r = {ev.get('tolerance', NA)}, normalise by {ev.get('normalize', NA)}, geodesics "
             f"{ev.get('geodesic', NA)}; t grid {ev.get('top_percents', NA)} %, d grid {ev.get('separations', NA)}"
             f"; bootstrap {ev.get('bootstrap_resamples', NA)} resamples, seed {ev.get('bootstrap_seed', NA)} |",
             ""]
    lines += ["### History", "", "Every command that wrote to this folder, oldest first; the configuration above is "
              "the last `bench run`'s (a later `run` may add methods or seeds, never change the split or metric).", "",
              "| # | command | kind | UTC | commit | computed |", "|---:|:---|:---|:---|:---|:---|"]
    for i, c in enumerate(commands, 1):
        lines.append(f"| {i} | `{c.command}` | {c.kind} | {c.utc} | `{c.commit}` | {c.wrote} |")
    if commands and not commands[0].recorded:
        lines.append("")
        lines.append("This folder was written before commands were recorded: only its first `bench run` is known.")
    lines.append("")
    packages = prov.get("packages", {})
    if packages:
        lines += ["Package versions: " + ", ".join(f"{k} {v if v else 'not installed'}"
                                                   for k, v in packages.items()), ""]
    if record.units:
        lines += ["### Chosen extraction and times per unit", "",
                  "| unit | method | seed | t (%) | d (×√area) | tuning F1 at (t, d) | fit | predict | per mesh "
                  "| tune | score | geodesics |",
                  "|:---|:---|---:|---:|---:|---:|---:|---:|---:|---:|---:|:---|"]
        for unit, rec in record.ordered_units():
            ex, t = rec.extraction, rec.times
            train_f1 = ex.get("tune_f1", ex.get("train_f1"))  # older runs tuned on train
            lines.append(f"| {unit} | {rec.method} | {rec.seed} | {ex.get('top_percent', NA)} | "
                         f"{ex.get('min_separation', NA)} | "
                         f"{f'{train_f1:.3f}' if isinstance(train_f1, (int, float)) else NA} | "
                         f"{_fmt_seconds(t.get('fit_s'))} | {_fmt_seconds(t.get('predict_s'))} | "
                         f"{_fmt_seconds(t.get('predict_per_mesh_s'))} | {_fmt_seconds(t.get('tune_s'))} | "
                         f"{_fmt_seconds(t.get('score_s'))} | "
                         f"{', '.join(rec.geodesic_backends_used) or NA} |")
        lines.append("")
    return lines


class PageParts:
    """The tables and figures the Markdown report shows, in its order, for the HTML page."""

    def __init__(self) -> None:
        self.tables: list = []
        self.figures: list = []

    def figure(self, path, title: str, caption: str = "") -> None:
        from reports.html_page import PageFigure

        if path:
            self.figures.append(PageFigure(Path(path).name, title, caption))


def _table_section(title: str, table: Table, folder: Path, intro: list[str] | None = None, *,
                   level: int = 2, parts: PageParts | None = None) -> list[str]:
    if parts is not None:
        parts.tables.append((table, intro or []))
    paths = table.write(folder)
    links = " · ".join(f"[{ext}]({p.name})" for ext, p in paths.items())
    return [f"{'#' * level} {title}", "", *(intro or []), table.to_markdown(), f"Files: {links}", ""]


def _figure(draw, what: str, log):
    """`draw()` -> the figure's path, or None; a figure that fails is logged and never stops the report."""
    try:
        return draw()
    except Exception as exc:  # a figure must not stop the report
        log(f"report: {what} skipped ({type(exc).__name__}: {exc})")
        return None


def _robustness_section(data, out: Path, meshes: RunMeshes, figure_faces: int | None, log,
                        parts: PageParts) -> list[str]:
    """Summary and per-level tables, GT transfer, F1-vs-strength figure and the perturbation
    grid; nothing when the run holds no perturbed rows (`bench robustness`)."""
    from reports import robustness as rb
    from reports.robustness_figures import f1_vs_strength, perturbation_grid

    results = data.run.results  # every row: the perturbed ones too
    if not rb.has_perturbations(results):
        return []
    lines = ["## Robustness", "",
             "Every unit as trained and tuned on clean data (no refitting, no retuning), scored on perturbed "
             "copies of the test meshes (`bench robustness`); the metric runs on each perturbed mesh with its "
             "own geodesics and area.", ""]
    for title, table in (("Retained F1 per method", rb.summary_table(results, **data.bootstrap)),
                         ("F1 per perturbation level", rb.robustness_table(results, **data.bootstrap))):
        lines += _table_section(title, table, out, level=3, parts=parts)
    transfer = (data.record.robustness or {}).get("perturbations", {})
    if transfer:
        lines += ["### Ground truth carried across", "",
                  "| perturbation | mean faces | GT moved, max (×√area) | GT moved, mean | GT points kept | dropped |",
                  "|:---|---:|---:|---:|---:|---:|"]
        for label in rb.perturbation_order(transfer):
            t = transfer[label]
            lines.append(f"| {label} | {t['faces_mean']:.0f} | {t['transfer_max']:.4f} | {t['transfer_mean']:.4f} | "
                         f"{t['gt_kept']} | {t['gt_dropped']} |")
        lines += ["", "Vertex-keeping perturbations (noise, refine, rotate, holes) keep GT indices (moved 0); "
                  "decimate and remesh move each GT point to the nearest corner of the closest face of the new "
                  "surface. Dropped: inside a hole, or merged onto one vertex.", ""]
    tolerance = float(data.config.get("eval", {}).get("tolerance", 0.05))
    repeat = repeatability_table(results, tolerance=tolerance, methods=data.methods, **data.bootstrap)
    if repeat is not None:
        lines += _table_section("Repeatability of the clean detections", repeat, out, level=3, parts=parts)
    for name, draw in (("f1_vs_strength.png", lambda p: f1_vs_strength(results, p, methods=data.methods,
                                                                         **data.bootstrap)),
                       ("repeatability.png", lambda p: repeatability_curves(results, p, methods=data.methods,
                                                                            tolerance=tolerance)),
                       ("perturbation_grid.png", lambda p: perturbation_grid(data, results, p, meshes=meshes,
                                                                             max_faces=figure_faces))):
        path = _figure(partial(draw, out / name), name, log)
        if path:
            lines += [f"![{name[:-4].replace('_', ' ')}]({path.name})", ""]
            parts.figure(path, name[:-4].replace("_", " ").capitalize())
    return lines


def _result_tables(data, out: Path, parts: PageParts) -> list[str]:
    """Table 1, the paired differences, Tables 2 and 3 and the per-category F1 (markdown lines;
    each table also written beside report.md and added to the page's `parts`)."""
    lines = _table_section("Table 1: detection", table1(data), out, parts=parts)
    paired = paired_table(data)
    if paired is not None:
        intro = ["Per test mesh, a reference's F1 minus a method's, like for like: the SchellingFormer on each "
                 "training loss against the other networks on the same loss (architecture), each network's "
                 "region-loss model against its BCE model (loss), and against the classical methods; the interval "
                 "is a 95% paired bootstrap CI over test meshes, each method's seeds averaged per mesh first.", ""]
        lines += _table_section("Paired differences", paired, out, intro, parts=parts)
    intro2 = [] if has_ablation_variants(data) else [
        "**This run holds no ablation variants** (methods named like "
        "`schellingformer[features=xyz,laplacian=off]`): the table shows the paper's numbers only.", ""]
    lines += _table_section("Table 2: SchellingFormer ablation", table2(data), out, intro2, parts=parts)
    intro3 = [f"CNN row: the suite's `{TABLE3_CNN}`, MeshCNN under the region loss; point CNN row: "
              f"`{TABLE3_POINT_CNN}` (see the notes below)."]
    if not data.has(TABLE3_CNN) and not data.has(TABLE3_POINT_CNN):
        intro3 = [f"**This run holds no CNN row** (neither `{TABLE3_CNN}` nor `{TABLE3_POINT_CNN}` was run)"
                  + ("" if data.has("schellingformer") else " and no SchellingFormer row")
                  + ": the table shows the paper's numbers only."]
    lines += _table_section("Table 3: CNN vs Transformer backbone", table3(data), out, intro3 + [""], parts=parts)
    lines += _table_section("Per-category F1", per_category(data), out, parts=parts)
    return lines


def _protocols_section(data, out: Path, parts: PageParts, log) -> list[str]:
    """The neighbouring benchmarks' metrics of the stored maps, KeypointNet's pooled mAP and
    the IoU-vs-threshold figure (or how to add them to an older run)."""
    protocols = protocols_table(data)
    if protocols is None:
        return ["## Other benchmarks' protocols", "", "This run holds no such rows (written before they existed): "
                f"`bench rescore {data.root}` adds them from the stored maps.", ""]
    intro = ["The same stored maps and extracted points under the neighbouring benchmarks' definitions "
             "(docs/protocols.md); each column's name is the metric's exact name in results.csv.", ""]
    lines = _table_section("Other benchmarks' protocols", protocols, out, intro, parts=parts)
    pooled = keypointnet_map_table(data)
    if pooled is not None:
        lines += _table_section("KeypointNet mAP, class-pooled", pooled, out, level=3, parts=parts)
    path = _figure(lambda: iou_vs_threshold(data, out / "iou_vs_threshold.png"), "IoU-vs-threshold figure", log)
    if path:
        lines += [f"![IoU against threshold]({path.name})", ""]
        parts.figure(path, "IoU against the geodesic threshold", "matched (one-to-one) and KeypointNet's form")
    return lines


def _figures_section(data, out: Path, parts: PageParts, log, meshes: RunMeshes, n_meshes: int,
                     figure_faces: int | None) -> list[str]:
    """F1 against r, the stored saliency on test meshes, the tuning grids, the loss and the
    learning curves, each with its caption or the reason it is absent."""
    lines = ["## Figures", ""]
    path = _figure(lambda: figures.f1_vs_tolerance(data, out / "f1_vs_tolerance.png"), "F1-vs-r figure", log)
    lines += [f"![F1 against tolerance r]({path.name})" if path else "No f1@r rows in this run: no F1-vs-r figure.",
              ""]
    parts.figure(path, "F1 against the tolerance r")
    lines += _saliency_figure(data, out, parts, log, meshes, n_meshes, figure_faces)
    path = _figure(lambda: figures.tuning_grids(data, out / "tuning_grids.png"), "tuning-grid figure", log)
    if path:
        lines += ["Tuning-split mean F1 over each method's (t, d) grid, the chosen cell boxed. An axis whose edge "
                  "was chosen grew outward (x1.5 steps, up to t 50%, d 0.5) and was tuned again; titles give how "
                  "often, and flag a choice left on a hard bound.", "", f"![tuning grids]({path.name})", ""]
        parts.figure(path, "Tuning-split F1 over each method's (t, d) grid", "the chosen cell boxed")
    path = _figure(lambda: figures.loss_curves(data, out / "loss_curves.png"), "loss-curve figure", log)
    lines += [f"![training loss curves]({path.name})" if path else
              "No learned method in this run stored a training log: no loss curves.", ""]
    parts.figure(path, "Training loss curves")
    return lines + _learning_curve_figure(data, out, parts, log)


def _saliency_figure(data, out: Path, parts: PageParts, log, meshes: RunMeshes, n_meshes: int,
                     figure_faces: int | None) -> list[str]:
    """The stored saliency of every method on the first test mesh of each category."""
    path = _figure(lambda: figures.saliency_grid(data, out / "saliency_grid.png", n_meshes=n_meshes,
                                                 meshes=meshes, max_faces=figure_faces), "saliency figure", log)
    if not path:
        return ["Saliency figure not drawn (no stored saliency, or the meshes could not be rebuilt "
                "from the dataset).", ""]
    chosen = figures.choose_meshes(data, n_meshes)
    parts.figure(path, "Stored saliency on test meshes", "red circles: GT; cyan crosses: predicted points")
    return [f"Stored saliency (min-max normalised) on test meshes {', '.join(m for m, _ in chosen)} (the "
            "first test mesh of each category, sorted); red circles: ground truth, cyan crosses: "
            "predicted points at the method's chosen (t, d)"
            + (f"; meshes above {figure_faces:,} faces are drawn simplified (display only), each point on "
               "the drawn surface nearest its vertex" if figure_faces else "") + ".", "",
            f"![saliency on test meshes]({path.name})", ""]


def _learning_curve_figure(data, out: Path, parts: PageParts, log) -> list[str]:
    """Validation F1 (or loss) against optimizer steps, one colour per method."""
    path = _figure(lambda: figures.learning_curves(data, out / "learning_curves.png"), "learning-curve figure",
                   log)
    if not path:
        return []
    quantity = figures.learning_quantity(figures.training_logs(data.root))
    what = ("Validation F1 (best extraction cell)" if quantity == "val_f1" else
            "Validation loss (no log recorded validation F1)" if quantity == "val_loss" else
            "Training loss (no log recorded validation values)")
    parts.figure(path, f"{what} against optimizer steps")
    return [f"{what} against optimizer steps (epochs for logs without steps): one colour per method, the "
            "lowest seed solid, other seeds thin; dots: each unit's best validation round.", "",
            f"![learning curves]({path.name})", ""]


def write_report(run_dir: str | Path, *, cache_dir: str | Path | None = None, n_meshes: int = 3,
                 log=None, html: bool = True, display_faces: int | None = None,
                 figure_faces: int | None = figures.FIGURE_FACES, display_cache: bool = True) -> Path:
    """Write RUN_DIR/report/ and return the path of report.md.

    The test meshes are rebuilt from the run's dataset once and shared by the figures and the
    page; their display meshes are made once per mesh and face budget and kept in the run
    folder (`reports.display`), so a later report reuses them.

    Args:
        run_dir: a run folder (run.json, results.csv, saliency/, units/, models/).
        cache_dir: geometry cache used to rebuild meshes for the saliency figure and the page's
            mesh browser (default cache).
        n_meshes: meshes in the saliency figure.
        log: callable for warnings (default: stderr).
        html: also write report/index.html (`reports.html_page`).
        display_faces: the page shows meshes above this many faces simplified (None: the default,
            `reports.html_payload.DISPLAY_FACES`).
        figure_faces: the mesh figures draw each mesh within this many faces (None: whole meshes).
        display_cache: read and write the run folder's display meshes (False: make them anew,
            in memory only).
    """
    log = log or (lambda m: print(m, file=sys.stderr))
    run_dir = Path(run_dir)
    out = run_dir / "report"
    out.mkdir(parents=True, exist_ok=True)
    data = report_data(run_dir)
    shown_ids = (sorted(set(data.results["mesh_id"].astype(str))) if html
                 else [m for m, _ in figures.choose_meshes(data, n_meshes)])
    meshes = RunMeshes(data, cache_dir=cache_dir, mesh_ids=shown_ids, display_cache=display_cache)
    lines = [f"# Report: {run_dir.name}", "",
             f"Dataset **{data.dataset}**, {data.results['mesh_id'].nunique()} test meshes, "
             f"methods: {', '.join(data.methods) or 'none'}. Generated from the stored results of `{run_dir}` "
             "(no method was re-run).", ""]

    parts = PageParts()
    lines += _result_tables(data, out, parts)
    lines += _protocols_section(data, out, parts, log)
    lines += _robustness_section(data, out, meshes, figure_faces, log, parts)
    lines += _figures_section(data, out, parts, log, meshes, n_meshes, figure_faces)

    budget = training_table(data)
    if budget is not None:
        lines += _table_section("Training budget", budget, out, parts=parts)

    lines += _provenance_section(data)
    lines += ["## Run configuration", "", "```json", json.dumps(data.config, indent=1), "```", ""]
    target = out / "report.md"
    target.write_text("\n".join(lines))
    if html:
        from reports.html_page import write_page
        from reports.html_payload import DISPLAY_FACES

        write_page(data, parts.tables, parts.figures, out, log=log, display_faces=display_faces or DISPLAY_FACES,
                   meshes=meshes)
    return target
