"""`bench profile`: per-stage timings of every method against mesh size.

Stages, each timed with one warm-up and the median of `repeats` repetitions:
- ``geometry``: per-mesh precompute shared by all methods (geodesic factorisation with its
  guard, GT distance fields) plus the SchellingFormer tokens (face features, kNN affinity);
- ``train_epoch``: one training epoch on `train_meshes` meshes of that size (learned only);
- ``inference``: `predict` on one mesh;
- ``extract_metrics``: shared extraction and scoring of one saliency map.
Each (method, mesh) runs in a forked child process so that its peak resident memory
(ru_maxrss) is its own. Meshes are bumpy icospheres of increasing resolution with a few GT
points (deterministic), so sizes are exact and every method sees the same inputs, and the
real-like poor-triangle meshes of `shapes.poor_meshes` (`--meshes`: by default the 56k-face
`real-size` mesh, the sliver-heavy `needle-scan` and `capsule-56k`, whose 100:1 band
triangles fail the heat guard).

A second table covers the evaluation alone, per mesh, each in its own child: the geodesic
backend the guard chose, the evaluator's construction (solver, guard, GT fields), the whole
(t, d) grid for a smooth saliency map and for uniform noise (the random baseline, the worst
case: hundreds of separated points), and the peak resident memory of that worker.
"""
from __future__ import annotations

import contextlib
import multiprocessing as mp
import platform
import resource
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from bench.mesh_evaluator import EvalParams, MeshEvaluator
from bench.provenance import provenance
from bench.store import atomic_write_json, atomic_write_text
from geometry.mesh import Mesh
from methods.registry import create_method, get_spec
from shapes.sample import Sample

DEFAULT_SUBDIVISIONS = (3, 4, 5)  # 1,280 / 5,120 / 20,480 faces
DEFAULT_POOR_MESHES = ("real-size", "needle-scan", "capsule-56k")


def profile_mesh(subdivisions: int, seed: int = 0) -> Sample:
    """A bumpy icosphere with 6 GT points at its largest bumps; (20 * 4**s) faces."""
    from shapes.poor_meshes import bumpy_sphere

    vertices, faces, axes = bumpy_sphere(subdivisions, n_bumps=6, height=0.4, width=0.3, seed=seed)
    unit = vertices / np.linalg.norm(vertices, axis=1, keepdims=True)
    gt = np.unique(np.argmax(unit @ axes.T, axis=0))
    mesh = Mesh(vertices, faces, name=f"bumpy-sphere-{len(faces)}")
    return Sample(mesh_id=mesh.name, category="profile", mesh=mesh, gt_points=gt)


_Result = TypeVar("_Result")


def timed(fn: Callable[[], _Result], repeats: int) -> tuple[float, _Result]:
    """Median seconds over `repeats` calls after one warm-up, and the last result."""
    result = fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), result


def profile_input(key) -> Sample:
    """An icosphere subdivision level (int) or a poor mesh name (str) -> the Sample to time."""
    if isinstance(key, str):
        from shapes.poor_meshes import poor_mesh

        return poor_mesh(key)
    return profile_mesh(key)


def _training_inputs(key, train_meshes: int) -> list[Sample]:
    if isinstance(key, str):
        return [profile_input(key)] * train_meshes
    return [profile_mesh(key, seed=1 + i) for i in range(train_meshes)]


def _profile_one(name: str, options: dict, key, repeats: int, train_meshes: int, queue) -> None:
    try:
        sample = profile_input(key)
        params = EvalParams()
        row = {"method": name, "mesh": sample.mesh_id, "faces": sample.mesh.n_faces,
               "vertices": sample.mesh.n_vertices}

        def geometry():
            from geometry.affinity import knn_gaussian_affinity
            from geometry.curvature import face_features

            fresh = Mesh(sample.mesh.vertices, sample.mesh.faces)
            evaluator = MeshEvaluator(Sample(sample.mesh_id, sample.category, fresh, sample.gt_points), params)
            face_features(fresh.vertices, fresh.faces, fresh.face_adjacency)
            knn_gaussian_affinity(fresh.face_centroids)
            return evaluator

        row["geometry_s"], evaluator = timed(geometry, repeats)
        row["geodesic"] = evaluator.geodesic_backend
        method = create_method(name, **options)
        if method.needs_training:
            train = _training_inputs(key, train_meshes)
            epochs = {"epochs": 1, "max_steps": None, "eval_every": None}  # one epoch, whatever the budget
            row["train_epoch_s"], _ = timed(lambda: create_method(name, **{**options, **epochs}).fit(
                train, seed=0), max(1, repeats // 2))
            method = create_method(name, **{**options, **epochs})
            method.fit(train, seed=0)
        else:
            method.fit([], seed=0)
            row["train_epoch_s"] = None
        row["inference_s"], saliency = timed(lambda: method.predict(sample.mesh), repeats)

        def extract_and_score():
            evaluator.solver.clear_cache()  # time the solves, not the cache
            return evaluator.score(saliency, top_percent=2.0, min_separation=0.1)

        row["extract_metrics_s"], _ = timed(extract_and_score, repeats)
        row["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        queue.put(row)
    except Exception as exc:  # reported in the table, not a crash of the whole profile
        queue.put({"method": name, "mesh": str(key), "faces": None, "error": f"{type(exc).__name__}: {exc}"})


def _profile_evaluation(key, repeats: int, queue) -> None:
    try:
        sample = profile_input(key)
        params = EvalParams()
        mesh = sample.mesh
        smooth = (np.sin(3.0 * mesh.vertices[:, 0] / mesh.bbox_diagonal)
                  + np.cos(2.0 * mesh.vertices[:, 1] / mesh.bbox_diagonal))
        noise = np.random.default_rng(0).random(mesh.n_vertices)
        row = {"mesh": sample.mesh_id, "faces": mesh.n_faces, "vertices": mesh.n_vertices}

        def build():
            fresh = Mesh(mesh.vertices, mesh.faces, name=mesh.name)
            return MeshEvaluator(Sample(sample.mesh_id, sample.category, fresh, sample.gt_points), params)

        row["build_s"], evaluator = timed(build, repeats)
        row["geodesic"] = evaluator.geodesic_backend
        for label, saliency in (("smooth", smooth), ("noise", noise)):
            def grid(saliency=saliency):
                evaluator.solver.clear_cache()  # time the grid's own solves, not the cache
                start = time.perf_counter()
                evaluator.grid_f1(saliency)
                return time.perf_counter() - start
            row[f"grid_{label}_s"] = statistics.median(grid() for _ in range(max(1, repeats)))
        row["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        queue.put(row)
    except Exception as exc:  # reported in the table
        queue.put({"mesh": str(key), "error": f"{type(exc).__name__}: {exc}"})


def _in_child(target, *args) -> dict:
    context = mp.get_context("fork")
    queue = context.Queue()
    child = context.Process(target=target, args=(*args, queue))
    child.start()
    row = queue.get()
    child.join()
    return row


def run_profile(methods: list[str], *, out: Path, subdivisions=DEFAULT_SUBDIVISIONS,
                poor_meshes=DEFAULT_POOR_MESHES, repeats: int = 3, train_meshes: int = 2, profile: str = "tiny",
                device: str = "cpu", log=print) -> Path:
    """Profile every method on every mesh, and the evaluation per mesh; writes profile.csv,
    profile_evaluation.csv, profile.md, profile.json and profile.png."""
    import pandas as pd

    out.mkdir(parents=True, exist_ok=True)
    inputs = [*subdivisions, *poor_meshes]
    evaluation = []
    for key in inputs:
        row = _in_child(_profile_evaluation, key, repeats)
        evaluation.append(row)
        log(f"evaluation {row['mesh']:<22}: " + (row.get("error") or
            f"{row['geodesic']}, build {row['build_s']:.2f} s, grid {row['grid_smooth_s']:.2f} s (smooth map) / "
            f"{row['grid_noise_s']:.2f} s (noise), peak {row['peak_rss_mib']:.0f} MiB"))
    rows = []
    for name in methods:
        options: dict[str, Any] = {"seed": 0}
        if get_spec(name).learned:
            options.update(profile=profile, device=device)
        for key in inputs:
            row = _in_child(_profile_one, name, options, key, repeats, train_meshes)
            rows.append(row)
            log(f"{name:<18} {row['mesh']:<22}: " + (row.get("error") or
                f"geometry {row['geometry_s']:.3f} s ({row['geodesic']}), inference {row['inference_s']:.3f} s, "
                f"extract+metrics {row['extract_metrics_s']:.3f} s, peak {row['peak_rss_mib']:.0f} MiB"))
    table = pd.DataFrame(rows)
    table.to_csv(out / "profile.csv", index=False)
    evaluation_table = pd.DataFrame(evaluation)
    evaluation_table.to_csv(out / "profile_evaluation.csv", index=False)
    atomic_write_text(out / "profile.md", profile_markdown(table) + "\n" + evaluation_markdown(evaluation_table))
    atomic_write_json(out / "profile.json", {"rows": rows, "evaluation": evaluation, "machine": machine_info(),
                                             "provenance": provenance(), "repeats": repeats,
                                             "learned_profile": profile, "train_meshes": train_meshes})
    plot_profile(table, out / "profile.png")
    return out / "profile.md"


def machine_info() -> dict:
    import os

    info: dict[str, Any] = {"processor": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
            "python": platform.python_version()}
    with contextlib.suppress(ValueError, OSError):
        info["memory_gib"] = round(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2 ** 30, 1)
    return info


def _cells(row, cols) -> list[str]:
    out = []
    for c, _ in cols:
        value = row.get(c)
        if value is None or (isinstance(value, float) and np.isnan(value)):
            out.append("–")
        else:
            out.append(f"{value:.0f}" if c == "peak_rss_mib" else f"{value:.4f}")
    return out


def profile_markdown(table) -> str:
    cols = [("geometry_s", "geometry s"), ("train_epoch_s", "train epoch s"), ("inference_s", "inference s"),
            ("extract_metrics_s", "extract+metrics s"), ("peak_rss_mib", "peak MiB")]
    lines = ["| method | mesh | faces | geodesic | " + " | ".join(label for _, label in cols) + " |",
             "|---|---|---:|---|" + "---:|" * len(cols)]
    for _, row in table.iterrows():
        if isinstance(row.get("error"), str):
            lines.append(f"| {row['method']} | {row['mesh']} | – | – | error: {row['error']} |"
                         + " |" * (len(cols) - 1))
            continue
        lines.append(f"| {row['method']} | {row['mesh']} | {row['faces']} | {row['geodesic']} | "
                     + " | ".join(_cells(row, cols)) + " |")
    info = machine_info()
    lines += ["", f"Median of repeated runs after a warm-up; machine: {info}."]
    return "\n".join(lines) + "\n"


def evaluation_markdown(table) -> str:
    """The per-mesh evaluation table: backend, construction, whole grid, memory."""
    cols = [("build_s", "evaluator build s"), ("grid_smooth_s", "grid s (smooth map)"),
            ("grid_noise_s", "grid s (noise)"), ("peak_rss_mib", "peak MiB")]
    lines = ["Evaluation per mesh: the (t, d) grid is every cell of the tuning grid at once (one greedy pass "
             "per d), on a fresh field cache.", "",
             "| mesh | faces | geodesic | " + " | ".join(label for _, label in cols) + " |",
             "|---|---:|---|" + "---:|" * len(cols)]
    for _, row in table.iterrows():
        if isinstance(row.get("error"), str):
            lines.append(f"| {row['mesh']} | – | – | error: {row['error']} |" + " |" * (len(cols) - 1))
            continue
        lines.append(f"| {row['mesh']} | {row['faces']} | {row['geodesic']} | " + " | ".join(_cells(row, cols)) + " |")
    return "\n".join(lines) + "\n"


def plot_profile(table, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stages = [("inference_s", "inference"), ("train_epoch_s", "train epoch"), ("extract_metrics_s", "extract+metrics")]
    fig, axes = plt.subplots(1, len(stages), figsize=(5 * len(stages), 4), dpi=120)
    ok = table[table["error"].isna()] if "error" in table else table
    methods = list(dict.fromkeys(ok["method"]))
    colours = {m: plt.get_cmap("tab10")(i % 10) for i, m in enumerate(methods)}  # same colour in every panel
    for ax, (col, label) in zip(axes, stages, strict=True):
        for method in methods:
            part = ok[ok["method"] == method].dropna(subset=[col])
            if len(part):
                ax.plot(part["faces"], part[col], marker="o", label=method, color=colours[method])
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("faces")
        ax.set_ylabel("seconds")
        ax.set_title(label)
        ax.grid(True, which="both", alpha=0.3)
    handles = [plt.Line2D([], [], color=colours[m], marker="o", label=m) for m in methods]
    fig.legend(handles=handles, loc="center right", fontsize=8)
    fig.subplots_adjust(right=0.86)
    fig.suptitle("Time per stage against mesh size (log-log)")
    fig.tight_layout(rect=(0, 0, 0.86, 1))
    fig.savefig(path)
    plt.close(fig)
