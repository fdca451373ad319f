"""The data of the HTML report page (`reports.html_page`): tables, per-mesh scores and the
meshes of the 3D browser, from the stored results of a run folder only.

[suite choices] that keep the page small, each recorded in the payload's `display` entry:
- a test mesh with more than `DISPLAY_FACES` faces is simplified for display only, to at most
  that many faces (`reports.display`: QSlim, cached in the run folder); each display vertex
  shows the saliency of its nearest original vertex, and GT and predicted points are drawn at
  the closest point of the shown surface to their original vertex (the vertex itself on a
  mesh shown whole);
- positions are quantised to 16 bits per axis over the mesh's bounding box, saliency (min-max
  normalised per map, as the extraction sees it) to 8 bits; arrays travel as base64 of
  little-endian bytes;
- the browser shows each method's lowest seed (its saliency, points and scores);
- GT and predicted markers sit `MARKER_LIFT` of the bounding-box diagonal off the surface along
  their original vertex's normal, so that the surface does not hide half of each.
"""
from __future__ import annotations

import base64
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd

from reports.display import DisplayMesh, DisplayMeshes, shown_mesh
from reports.table_model import Table

DISPLAY_FACES = 3000
MARKER_LIFT = 0.006
MESH_METRICS = ("f1", "tpr", "fdr", "mde")
_NUMBER = re.compile(r"[+-]?\d+(?:\.\d+)?(?:e[+-]?\d+)?")


def sort_key(text: str) -> float | None:
    """The first number of a display cell ('0.593 [0.55, 0.63]' -> 0.593, '−0.02' -> -0.02), or None."""
    match = _NUMBER.search(str(text).replace("−", "-"))
    return float(match.group()) if match else None


def table_payload(table: Table, intro: list[str] | None = None, run_methods=()) -> dict:
    """A report `Table` as the page renders it: display text, best-value marks, sort keys and,
    per row, the run's method it belongs to (None for rows of the paper only)."""
    known = set(run_methods)
    methods = [r.get("method") if isinstance(r, dict) else None for r in table.records]
    methods = [m if m in known else None for m in methods] + [None] * (len(table.rows) - len(methods))
    return {"name": table.name, "title": table.title, "columns": list(table.columns),
            "intro": [line for line in (intro or []) if line],
            "rows": [{"method": method,
                      "cells": [{"t": c.text, "b": bool(c.bold), "k": sort_key(c.text)} for c in row]}
                     for row, method in zip(table.rows, methods, strict=True)],
            "notes": list(table.notes)}


def encode(array: np.ndarray, dtype: str) -> str:
    """base64 of `array` as little-endian `dtype` ('<u1', '<u2', '<u4')."""
    return base64.b64encode(np.ascontiguousarray(array, dtype=np.dtype(dtype)).tobytes()).decode("ascii")


def _minmax(values: np.ndarray) -> np.ndarray:
    lo, hi = float(values.min()), float(values.max())
    return (values - lo) / (hi - lo) if hi > lo else np.zeros_like(values)


def mesh_payload(sample, maps: dict[str, np.ndarray], points: dict[str, tuple[list, list]],
                 scores: dict[str, dict], max_faces: int = DISPLAY_FACES, shown: DisplayMesh | None = None) -> dict:
    """One test mesh of the browser.

    Args:
        sample: the test `Sample` (mesh and GT vertex ids).
        maps: {method: (V,) stored saliency} (methods without a stored map are left out).
        points: {method: (predicted vertex ids, matched (pred index, GT index) pairs, or None
            when the run did not store them)}.
        scores: {method: {metric: value}} of this mesh.
        max_faces: display size (see `reports.display`).
        shown: the display mesh of `sample` within `max_faces` (made here when None).
    """
    mesh = sample.mesh
    if shown is None:
        shown = shown_mesh(mesh, max_faces)
    vertices, faces, origin = shown.vertices, shown.faces, shown.origin
    lo = vertices.min(axis=0)
    span = np.maximum(vertices.max(axis=0) - lo, 1e-12)
    quantised = np.rint((vertices - lo) / span * 65535)
    face_type = "<u2" if len(vertices) <= 65536 else "<u4"
    gt = np.asarray(sample.gt_points, np.int64)
    # every marked vertex of the mesh placed once: on the shown surface, lifted along its normal
    marked = np.unique(np.concatenate([gt, *(np.asarray(pred, np.int64).reshape(-1) for pred, _ in points.values())]))
    placed = np.round(shown.surface_points(mesh, marked)
                      + MARKER_LIFT * mesh.bbox_diagonal * mesh.vertex_normals[marked], 5)

    def xyz(ids) -> list:
        return placed[np.searchsorted(marked, np.asarray(ids, np.int64).reshape(-1))].tolist()

    methods = {}
    for method in dict.fromkeys(list(maps) + list(points) + list(scores)):
        entry: dict = {"scores": {k: _clean(v) for k, v in scores.get(method, {}).items()}}
        if method in maps:
            entry["saliency"] = encode(np.rint(_minmax(np.asarray(maps[method], np.float64))[origin] * 255), "<u1")
        if method in points:
            predicted, pairs = points[method]
            entry["pred"] = xyz(predicted)
            if pairs is not None:
                matched_pred = {int(p) for p, _ in pairs}
                entry["pred_matched"] = [i in matched_pred for i in range(len(predicted))]
                entry["gt_matched"] = sorted({int(g) for _, g in pairs})
        methods[method] = entry
    return {"id": sample.mesh_id, "category": sample.category, "n_faces": int(mesh.n_faces),
            "display_faces": int(len(faces)), "lo": lo.tolist(), "span": span.tolist(),
            "vertices": encode(quantised, "<u2"), "faces": encode(faces, face_type), "face_type": face_type,
            "gt": xyz(gt), "methods": methods}


def _clean(value):
    return None if value is None or (isinstance(value, float) and not math.isfinite(value)) else float(value)


def per_mesh_scores(results: pd.DataFrame, seeds: dict[str, int]) -> dict[str, dict[str, dict]]:
    """{mesh_id: {method: {metric: value}}} of the test rows, each method at its shown seed."""
    rows = results[results["metric"].isin(MESH_METRICS)]
    out: dict = {}
    for (method, seed, mesh_id, metric), value in rows.groupby(
            ["method", "seed", "mesh_id", "metric"], sort=False)["value"].first().items():
        if seeds.get(method) == int(seed):
            out.setdefault(str(mesh_id), {}).setdefault(method, {})[metric] = float(value)
    return out


def shown_seeds(results: pd.DataFrame) -> dict[str, int]:
    """The seed the browser shows per method: its lowest."""
    return {m: int(part["seed"].min()) for m, part in results.groupby("method", sort=False)}


def unit_records(run_root: Path, methods: list[str], seeds: dict[str, int]) -> dict[str, dict]:
    """{method: the stored record of its shown unit} (units/<unit>.json; {} when unreadable)."""
    from bench.store import RunFolderError, RunStore, read_json

    store = RunStore(run_root)
    out = {}
    for method in methods:
        if method in seeds:
            try:
                out[method] = read_json(store.unit_json(store.unit_name(method, seeds[method])))
            except (OSError, RunFolderError):
                out[method] = {}
    return out


def mesh_records(run_root: Path, samples: dict, methods: list[str], seeds: dict[str, int], scores: dict,
                 log, max_faces: int = DISPLAY_FACES, displays: DisplayMeshes | None = None) -> list[dict]:
    """Every test mesh of `samples` (sorted by category, then id) with each method's stored
    map, points and scores, each mesh within `max_faces` faces from `displays` (the run
    folder's display cache when None). A unit without stored pairs (a run evaluated before they
    were recorded) has its points drawn without the matched / unmatched distinction, and is
    named once in the log."""
    from bench.store import RunStore

    store = RunStore(run_root)
    displays = displays or DisplayMeshes(run_root)
    units = unit_records(run_root, methods, seeds)
    out, unpaired = [], set()
    for mesh_id, sample in sorted(samples.items(), key=lambda kv: (kv[1].category, kv[0])):
        maps, points = {}, {}
        for method in methods:
            if method not in seeds:
                continue
            saliency = store.load_saliency(method, seeds[method], mesh_id, sample.mesh.n_vertices)
            if saliency is not None:
                maps[method] = saliency
            record = units.get(method, {})
            predicted = record.get("predicted_points", {}).get(mesh_id)
            if predicted is not None:
                pairs = record.get("matched_pairs", {}).get(mesh_id)
                if pairs is None:
                    unpaired.add(method)
                points[method] = (predicted, pairs)
        out.append(mesh_payload(sample, maps, points, scores.get(mesh_id, {}), max_faces,
                                displays.get(mesh_id, sample.mesh, max_faces)))
    if unpaired:
        log(f"report: {', '.join(sorted(unpaired))}: no matched pairs stored (evaluated by an older version); "
            f"their points are drawn without the matched / unmatched distinction (rerun the run to store them)")
    return out
